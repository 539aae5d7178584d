//! The H.264 and HEVC bitstream facts that splicing copied and re-encoded video needs:
//! the NAL units of an MP4 sample (length-prefixed), the parameter sets of its `avcC` /
//! `hvcC` record, the kind of a keyframe (IDR, CRA, other), and the conversion of an
//! encoder's Annex B output (start codes) to the source's NAL length size.
//!
//! Pure byte work, no FFmpeg: every function here is tested on hand-made streams.

/// The codecs smart rendering splices.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NalCodec {
    H264,
    Hevc,
}

/// How a copied stream is framed: its NAL length size and the parameter sets of its
/// sample description, in the order a decoder needs them (VPS, SPS, PPS).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SampleFormat {
    pub codec: NalCodec,
    pub length_size: usize,
    pub parameter_sets: Vec<Vec<u8>>,
}

/// What a keyframe sample starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyKind {
    /// A closed GOP starts here: nothing after it in decode order refers to what came before.
    Idr,
    /// An HEVC CRA (or BLA): an open GOP whose leading pictures (RASL) refer back; decoding
    /// may start here when they are dropped and an end of sequence comes first.
    Cra,
    /// Anything else (an H.264 I slice without IDR, a recovery point): decoding cannot
    /// safely start here.
    Other,
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!(
                "the codec record ends inside {what} (byte {} of {})",
                self.at,
                self.bytes.len()
            ));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u8(&mut self, what: &str) -> Result<u8, String> {
        Ok(self.take(1, what)?[0])
    }
    fn u16(&mut self, what: &str) -> Result<usize, String> {
        let b = self.take(2, what)?;
        Ok(u16::from_be_bytes([b[0], b[1]]) as usize)
    }
}

/// Parse an MP4 codec record (`avcC` for H.264, `hvcC` for HEVC, as FFmpeg's `extradata`).
/// Annex B extradata (from a transport stream) is refused: its samples carry start codes.
pub fn parse_sample_format(codec: NalCodec, extradata: &[u8]) -> Result<SampleFormat, String> {
    if extradata.first() != Some(&1) {
        return Err(match extradata.is_empty() {
            true => "the stream has no codec record (avcC/hvcC)".into(),
            false => "the codec record is not an MP4 avcC/hvcC record (Annex B?)".into(),
        });
    }
    let mut r = Reader {
        bytes: extradata,
        at: 0,
    };
    let mut sets = Vec::new();
    let length_size;
    match codec {
        NalCodec::H264 => {
            r.take(4, "the avcC header")?;
            length_size = (r.u8("the NAL length size")? & 3) as usize + 1;
            let sps = r.u8("the SPS count")? & 0x1f;
            for _ in 0..sps {
                let n = r.u16("an SPS length")?;
                sets.push(r.take(n, "an SPS")?.to_vec());
            }
            let pps = r.u8("the PPS count")?;
            for _ in 0..pps {
                let n = r.u16("a PPS length")?;
                sets.push(r.take(n, "a PPS")?.to_vec());
            }
        }
        NalCodec::Hevc => {
            r.take(21, "the hvcC header")?;
            length_size = (r.u8("the NAL length size")? & 3) as usize + 1;
            let arrays = r.u8("the array count")?;
            let mut by_type: Vec<(u8, Vec<u8>)> = Vec::new();
            for _ in 0..arrays {
                let kind = r.u8("an array type")? & 0x3f;
                let count = r.u16("a NAL count")?;
                for _ in 0..count {
                    let n = r.u16("a NAL length")?;
                    by_type.push((kind, r.take(n, "a parameter set")?.to_vec()));
                }
            }
            // VPS, SPS, PPS first, in that order; SEI arrays after.
            by_type.sort_by_key(|(k, _)| *k);
            sets.extend(
                by_type
                    .into_iter()
                    .filter(|(k, _)| (32..=34).contains(k))
                    .map(|(_, n)| n),
            );
        }
    }
    if length_size == 3 {
        return Err("the codec record declares 3-byte NAL lengths, which MP4 forbids".into());
    }
    Ok(SampleFormat {
        codec,
        length_size,
        parameter_sets: sets,
    })
}

/// The NAL units of a length-prefixed sample.
pub fn sample_units(sample: &[u8], length_size: usize) -> Result<Vec<&[u8]>, String> {
    let mut units = Vec::new();
    let mut at = 0;
    while at < sample.len() {
        let Some(len_bytes) = sample.get(at..at + length_size) else {
            return Err(format!(
                "a sample ends inside a NAL length ({} of {} bytes)",
                at,
                sample.len()
            ));
        };
        let n = len_bytes.iter().fold(0usize, |a, &b| (a << 8) | b as usize);
        at += length_size;
        let Some(unit) = sample.get(at..at + n) else {
            return Err(format!(
                "a NAL unit of {n} bytes runs past its sample ({} bytes)",
                sample.len()
            ));
        };
        units.push(unit);
        at += n;
    }
    Ok(units)
}

/// The NAL units of an Annex B byte stream (what x264 and x265 output without a global
/// header), with start codes and trailing zero bytes removed.
pub fn annexb_units(stream: &[u8]) -> Vec<&[u8]> {
    let mut starts = Vec::new();
    let mut i = 0;
    while i + 3 <= stream.len() {
        if stream[i] == 0 && stream[i + 1] == 0 && stream[i + 2] == 1 {
            starts.push(i + 3);
            i += 3;
        } else {
            i += 1;
        }
    }
    let mut units = Vec::new();
    for (j, &s) in starts.iter().enumerate() {
        let end = starts.get(j + 1).map_or(stream.len(), |&n| n - 3);
        let mut unit = &stream[s..end.max(s)];
        while let Some((&0, rest)) = unit.split_last() {
            unit = rest;
        }
        if !unit.is_empty() {
            units.push(unit);
        }
    }
    units
}

/// `units` as one sample with `length_size`-byte big-endian lengths.
pub fn length_prefixed<'a>(
    units: impl IntoIterator<Item = &'a [u8]>,
    length_size: usize,
) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    for u in units {
        let max = if length_size >= 8 {
            usize::MAX
        } else {
            (1usize << (8 * length_size)) - 1
        };
        if u.len() > max {
            return Err(format!(
                "a NAL unit of {} bytes does not fit the stream's {length_size}-byte lengths",
                u.len()
            ));
        }
        for k in (0..length_size).rev() {
            out.push((u.len() >> (8 * k)) as u8);
        }
        out.extend_from_slice(u);
    }
    Ok(out)
}

/// The NAL unit type of `unit`.
pub fn unit_type(codec: NalCodec, unit: &[u8]) -> u8 {
    match (codec, unit.first()) {
        (NalCodec::H264, Some(b)) => b & 0x1f,
        (NalCodec::Hevc, Some(b)) => (b >> 1) & 0x3f,
        (_, None) => 0,
    }
}

/// Whether `unit` is a coded picture's slice (not a parameter set, SEI or delimiter).
pub fn is_slice(codec: NalCodec, unit: &[u8]) -> bool {
    let t = unit_type(codec, unit);
    match codec {
        NalCodec::H264 => (1..=5).contains(&t),
        NalCodec::Hevc => t <= 31,
    }
}

/// What the keyframe `sample` starts, from its first slice.
pub fn key_kind(format: &SampleFormat, sample: &[u8]) -> Result<KeyKind, String> {
    let units = sample_units(sample, format.length_size)?;
    let Some(slice) = units.into_iter().find(|u| is_slice(format.codec, u)) else {
        return Ok(KeyKind::Other);
    };
    let t = unit_type(format.codec, slice);
    Ok(match format.codec {
        NalCodec::H264 if t == 5 => KeyKind::Idr,
        NalCodec::Hevc if t == 19 || t == 20 => KeyKind::Idr,
        NalCodec::Hevc if (16..=18).contains(&t) || t == 21 => KeyKind::Cra,
        _ => KeyKind::Other,
    })
}

/// HEVC splicing: the CRA slices of a length-prefixed `sample` relabelled BLA_W_LP, the
/// standard's own way to start decoding at a CRA after other pictures (its leading pictures,
/// which refer to what came before, are then not decoded; the copy drops them). The slice
/// syntax of the two types is the same, so only the NAL header changes. Unlike an
/// end-of-sequence before the CRA (which makes FFmpeg discard the pictures still waiting
/// for output), a BLA outputs them first.
pub fn cra_as_bla(sample: &mut [u8], length_size: usize) -> Result<(), String> {
    let mut at = 0;
    while at < sample.len() {
        let Some(len_bytes) = sample.get(at..at + length_size) else {
            return Err("a sample ends inside a NAL length".into());
        };
        let n = len_bytes.iter().fold(0usize, |a, &b| (a << 8) | b as usize);
        at += length_size;
        if at + n > sample.len() {
            return Err("a NAL unit runs past its sample".into());
        }
        if n > 0 && (sample[at] >> 1) & 0x3f == 21 {
            sample[at] = (sample[at] & 0x81) | (16 << 1);
        }
        at += n;
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn avcc(sps: &[u8], pps: &[u8]) -> Vec<u8> {
        let mut v = vec![1, 0x64, 0, 0x1e, 0xff, 0xe1];
        v.extend_from_slice(&(sps.len() as u16).to_be_bytes());
        v.extend_from_slice(sps);
        v.push(1);
        v.extend_from_slice(&(pps.len() as u16).to_be_bytes());
        v.extend_from_slice(pps);
        v
    }

    #[test]
    fn an_avcc_record_gives_its_sets_and_length_size() {
        let f = parse_sample_format(NalCodec::H264, &avcc(&[0x67, 1, 2], &[0x68, 3])).unwrap();
        assert_eq!(f.length_size, 4);
        assert_eq!(f.parameter_sets, vec![vec![0x67, 1, 2], vec![0x68, 3]]);
        // Truncated inside the PPS: an error naming it.
        let mut short = avcc(&[0x67, 1, 2], &[0x68, 3]);
        short.pop();
        let e = parse_sample_format(NalCodec::H264, &short).unwrap_err();
        assert!(e.contains("a PPS"), "{e}");
        assert!(parse_sample_format(NalCodec::H264, &[0, 0, 0, 1, 0x67]).is_err());
        assert!(parse_sample_format(NalCodec::H264, &[]).is_err());
    }

    #[test]
    fn an_hvcc_record_gives_vps_sps_pps_in_order() {
        let mut v = vec![1];
        v.extend_from_slice(&[0; 20]);
        v.push(0xf3); // 4-byte lengths
        v.push(3);
        for (kind, nal) in [
            (34u8, vec![0x44, 1]),
            (32, vec![0x40, 1]),
            (33, vec![0x42, 1]),
        ] {
            v.push(0x80 | kind);
            v.extend_from_slice(&1u16.to_be_bytes());
            v.extend_from_slice(&(nal.len() as u16).to_be_bytes());
            v.extend_from_slice(&nal);
        }
        let f = parse_sample_format(NalCodec::Hevc, &v).unwrap();
        assert_eq!(f.length_size, 4);
        let types: Vec<u8> = f
            .parameter_sets
            .iter()
            .map(|n| unit_type(NalCodec::Hevc, n))
            .collect();
        assert_eq!(types, vec![32, 33, 34]);
    }

    #[test]
    fn annex_b_round_trips_to_length_prefixed_units() {
        let stream = [
            0, 0, 0, 1, 0x67, 9, 9, 0, 0, 1, 0x68, 7, 0, 0, 0, 0, 1, 0x65, 1, 2, 3,
        ];
        let units = annexb_units(&stream);
        assert_eq!(
            units,
            vec![&[0x67, 9, 9][..], &[0x68, 7][..], &[0x65, 1, 2, 3][..]]
        );
        let sample = length_prefixed(units.iter().copied(), 4).unwrap();
        assert_eq!(sample_units(&sample, 4).unwrap(), units);
        let f = SampleFormat {
            codec: NalCodec::H264,
            length_size: 4,
            parameter_sets: vec![],
        };
        assert_eq!(key_kind(&f, &sample).unwrap(), KeyKind::Idr);
        assert!(length_prefixed([&[0u8; 300][..]], 1).is_err());
        // A length that runs past the sample is an error, not a panic.
        assert!(sample_units(&[0, 0, 0, 9, 1], 4).is_err());
    }

    #[test]
    fn hevc_key_kinds() {
        let f = SampleFormat {
            codec: NalCodec::Hevc,
            length_size: 2,
            parameter_sets: vec![],
        };
        let sample = |t: u8| length_prefixed([&[39 << 1, 1][..], &[t << 1, 1, 0xaf][..]], 2);
        assert_eq!(key_kind(&f, &sample(20).unwrap()).unwrap(), KeyKind::Idr);
        assert_eq!(key_kind(&f, &sample(21).unwrap()).unwrap(), KeyKind::Cra);
        assert_eq!(key_kind(&f, &sample(1).unwrap()).unwrap(), KeyKind::Other);
        let mut cra = sample(21).unwrap();
        cra_as_bla(&mut cra, 2).unwrap();
        let types: Vec<u8> = sample_units(&cra, 2)
            .unwrap()
            .iter()
            .map(|u| unit_type(NalCodec::Hevc, u))
            .collect();
        assert_eq!(types, vec![39, 16], "the SEI untouched, the CRA a BLA");
        assert_eq!(key_kind(&f, &cra).unwrap(), KeyKind::Cra);
        assert!(cra_as_bla(&mut [0, 0, 0, 9], 2).is_err());
    }
}
