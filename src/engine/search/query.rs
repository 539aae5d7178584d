//! The query `W`: phone labels with lengths. Lengths come either explicitly (TTS timing, a
//! recorded take, `--durations`) or from [`DurationModel`]: the speaker's own median length
//! of each phoneme in the aligned corpus, scaled by the local speaking rate around the
//! insertion point.
//!
//! Must not run G2P itself beyond calling the `transcript::G2p` it is given, and must not
//! read files.

use std::collections::HashMap;

use super::corpus::{normalize_label, Corpus};
use super::SearchError;
use crate::transcript::viseme::{phoneme_identity, viseme_of};
use crate::transcript::{G2p, OovPronouncer};

/// One query phone: a label (ARPABET, stress optional; IPA; or `sp`) and its length in seconds.
#[derive(Debug, Clone, PartialEq)]
pub struct QueryPhone {
    pub label: String,
    pub duration: f64,
}

/// The phones to synthesize.
#[derive(Debug, Clone, PartialEq)]
pub struct Query {
    pub phones: Vec<QueryPhone>,
}

impl Query {
    /// Validates: at least one phone, known labels, finite non-negative durations.
    pub fn new(phones: Vec<QueryPhone>) -> Result<Self, SearchError> {
        if phones.is_empty() {
            return Err(SearchError::BadQuery("the query has no phones".into()));
        }
        for (i, p) in phones.iter().enumerate() {
            if viseme_of(&normalize_label(&p.label)).is_none() {
                return Err(SearchError::BadQuery(format!(
                    "phone {i} {:?} is neither an ARPABET nor an IPA phone (expected e.g. AA1, K, ʃ or sp)",
                    p.label
                )));
            }
            if !(p.duration.is_finite() && p.duration >= 0.0) {
                return Err(SearchError::BadQuery(format!(
                    "phone {i} {:?} has length {}; expected a finite length ≥ 0 s",
                    p.label, p.duration
                )));
            }
        }
        Ok(Self { phones })
    }

    /// Labels with explicit durations, or durations from `model` at time `at`.
    pub fn from_labels(
        labels: &[String],
        durations: Option<&[f64]>,
        model: &DurationModel,
        at: Option<f64>,
    ) -> Result<Self, SearchError> {
        let durations = match durations {
            Some(d) if d.len() != labels.len() => {
                return Err(SearchError::BadQuery(format!(
                    "{} durations given for {} phones",
                    d.len(),
                    labels.len()
                )))
            }
            Some(d) => d.to_vec(),
            None => model.durations(labels, at),
        };
        Self::new(
            labels
                .iter()
                .zip(durations)
                .map(|(l, d)| QueryPhone {
                    label: l.clone(),
                    duration: d,
                })
                .collect(),
        )
    }

    /// Parse `"F AA1 K S"` (whitespace-separated ARPABET).
    pub fn parse(
        arpabet: &str,
        durations: Option<&[f64]>,
        model: &DurationModel,
        at: Option<f64>,
    ) -> Result<Self, SearchError> {
        let labels: Vec<String> = arpabet.split_whitespace().map(str::to_string).collect();
        Self::from_labels(&labels, durations, model, at)
    }

    /// The phones of `text` (primary pronunciations from `g2p`), lengths from `model`.
    pub fn from_text<P: OovPronouncer + ?Sized>(
        text: &str,
        g2p: &G2p<P>,
        model: &DurationModel,
        at: Option<f64>,
    ) -> Result<Self, SearchError> {
        let words = crate::transcript::words_from_text(text);
        let mut labels = Vec::new();
        for (i, w) in words.iter().enumerate() {
            let next = words.get(i + 1).map(|n| n.text.as_str());
            let p = g2p.pronounce_token(&w.text, next).map_err(|e| {
                SearchError::BadQuery(format!("cannot pronounce {:?}: {e}", w.text))
            })?;
            labels.extend(p.phones);
        }
        Self::from_labels(&labels, None, model, at)
    }

    pub fn len(&self) -> usize {
        self.phones.len()
    }

    pub fn is_empty(&self) -> bool {
        self.phones.is_empty()
    }

    pub fn labels(&self) -> Vec<String> {
        self.phones.iter().map(|p| p.label.clone()).collect()
    }
}

/// Parse `--durations 0.09,0.12,…` (seconds).
pub fn parse_durations(text: &str) -> Result<Vec<f64>, SearchError> {
    text.split(',')
        .map(|s| {
            s.trim().parse::<f64>().map_err(|_| {
                SearchError::BadQuery(format!("duration {s:?} is not a number of seconds"))
            })
        })
        .collect()
}

/// Typical phone lengths in seconds (read-speech averages in the range TIMIT reports), used
/// when the corpus has no instance of a phoneme and for the synthetic benchmark corpus.
pub fn typical_duration(label: &str) -> f64 {
    let label = normalize_label(label);
    match phoneme_identity(&label) {
        "sp" => 0.25,
        "AA" | "AE" | "AW" | "AY" | "OY" => 0.13,
        "AO" | "EY" | "OW" => 0.12,
        "ER" | "IY" | "UW" => 0.10,
        "EH" | "UH" => 0.08,
        "AH" | "IH" => 0.06,
        "S" | "SH" | "Z" | "ZH" | "F" | "CH" => 0.10,
        "TH" | "V" | "JH" | "HH" => 0.07,
        "DH" => 0.04,
        "P" | "T" | "K" => 0.07,
        "B" | "D" | "G" => 0.06,
        "M" | "N" | "NG" | "L" | "R" | "W" | "Y" => 0.06,
        _ => 0.08,
    }
}

/// Phone lengths from the speaker's aligned phones.
#[derive(Debug, Clone, Default)]
pub struct DurationModel {
    /// Median length per phoneme identity.
    medians: HashMap<String, f64>,
    /// Speech phones as (start time, length / median of its phoneme), by start time.
    rates: Vec<(f64, f64)>,
}

/// How many speech phones around the insertion point set the local rate.
const RATE_NEIGHBOURS: usize = 60;

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    })
}

impl DurationModel {
    /// A model that knows nothing: [`typical_duration`] for every phone, rate 1.
    pub fn typical() -> Self {
        Self::default()
    }

    /// Medians and local rates from the corpus's speech phones (silences ignored).
    pub fn from_corpus(corpus: &Corpus) -> Self {
        let mut by_phone: HashMap<String, Vec<f64>> = HashMap::new();
        for (i, l) in corpus.labels.iter().enumerate() {
            if l != "sp" && corpus.dur[i] > 0.0 {
                by_phone
                    .entry(phoneme_identity(l).to_string())
                    .or_default()
                    .push(corpus.dur[i]);
            }
        }
        let medians: HashMap<String, f64> = by_phone
            .into_iter()
            .filter_map(|(k, mut v)| median(&mut v).map(|m| (k, m)))
            .collect();
        let mut rates: Vec<(f64, f64)> = corpus
            .labels
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let m = medians.get(phoneme_identity(l))?;
                (l != "sp" && *m > 0.0).then(|| (corpus.start[i], corpus.dur[i] / m))
            })
            .collect();
        rates.sort_by(|a, b| a.0.total_cmp(&b.0));
        Self { medians, rates }
    }

    /// The speaker's median length of `label` (stress ignored), else the typical length.
    pub fn median(&self, label: &str) -> f64 {
        let label = normalize_label(label);
        self.medians
            .get(phoneme_identity(&label))
            .copied()
            .unwrap_or_else(|| typical_duration(&label))
    }

    /// Local speaking rate at time `at`: the median, over the [`RATE_NEIGHBOURS`] speech
    /// phones nearest in time, of length / median length (1 = the speaker's usual pace,
    /// 1.2 = 20 % slower).
    pub fn local_rate(&self, at: f64) -> f64 {
        if self.rates.is_empty() || !at.is_finite() {
            return 1.0;
        }
        let mid = self.rates.partition_point(|r| r.0 < at);
        let (mut lo, mut hi) = (mid, mid);
        while hi - lo < RATE_NEIGHBOURS && (lo > 0 || hi < self.rates.len()) {
            let left = lo.checked_sub(1).map(|i| at - self.rates[i].0);
            let right = self.rates.get(hi).map(|r| r.0 - at);
            match (left, right) {
                (Some(l), Some(r)) if l <= r => lo -= 1,
                (Some(_), None) => lo -= 1,
                _ => hi += 1,
            }
        }
        let mut window: Vec<f64> = self.rates[lo..hi].iter().map(|r| r.1).collect();
        median(&mut window).unwrap_or(1.0)
    }

    /// Lengths for `labels` inserted at time `at` (`None`: the speaker's overall pace).
    pub fn durations(&self, labels: &[String], at: Option<f64>) -> Vec<f64> {
        let rate = at.map_or(1.0, |t| self.local_rate(t));
        labels.iter().map(|l| self.median(l) * rate).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::corpus::CorpusPhone;
    use super::*;

    fn corpus(phones: &[(&str, f64)]) -> Corpus {
        let mut t = 0.0;
        let v: Vec<CorpusPhone> = phones
            .iter()
            .map(|(l, d)| {
                let p = CorpusPhone {
                    label: l.to_string(),
                    start: t,
                    end: t + d,
                };
                t += d;
                p
            })
            .collect();
        Corpus::new(&v).unwrap()
    }

    #[test]
    fn medians_and_local_rate() {
        // First half spoken at 0.1 s per AA, second half at 0.2 s.
        let mut phones = vec![("AA", 0.1); 100];
        phones.extend(vec![("AA", 0.2); 100]);
        let c = corpus(&phones);
        let m = DurationModel::from_corpus(&c);
        assert!((m.median("AA1") - 0.15).abs() < 1e-12);
        assert!((m.local_rate(1.0) - 0.1 / 0.15).abs() < 1e-9);
        assert!((m.local_rate(25.0) - 0.2 / 0.15).abs() < 1e-9);
        let d = m.durations(&["AA0".into(), "K".into()], Some(1.0));
        assert!((d[0] - 0.1).abs() < 1e-9);
        assert!((d[1] - typical_duration("K") * 0.1 / 0.15).abs() < 1e-9);
    }

    #[test]
    fn query_validation() {
        let m = DurationModel::typical();
        assert!(Query::parse("F AA1 K S", None, &m, None).is_ok());
        assert!(Query::parse("", None, &m, None).is_err());
        assert!(Query::parse("F XX", None, &m, None).is_err());
        assert!(Query::parse("F AA1", Some(&[0.1]), &m, None).is_err());
        assert!(Query::parse("F AA1", Some(&[0.1, f64::NAN]), &m, None).is_err());
        let q = Query::parse(
            "F AA1",
            Some(&parse_durations("0.09, 0.12").unwrap()),
            &m,
            None,
        )
        .unwrap();
        assert_eq!(q.phones[1].duration, 0.12);
        assert!(parse_durations("0.1,x").is_err());
    }
}
