//! Spelling out numbers the way an American speaker reads them: cardinals, ordinals, years,
//! decimals, percentages, currency amounts, decades and clock times.
//!
//! Input is one token already stripped of surrounding punctuation ("1,250", "$5.50", "3rd",
//! "2019", "1990s", "50%", "10:30"); output is lower-case words that CMUdict knows
//! ("one thousand two hundred fifty"). `None` when the token is not a number. No I/O.

const ONES: [&str; 20] = [
    "zero",
    "one",
    "two",
    "three",
    "four",
    "five",
    "six",
    "seven",
    "eight",
    "nine",
    "ten",
    "eleven",
    "twelve",
    "thirteen",
    "fourteen",
    "fifteen",
    "sixteen",
    "seventeen",
    "eighteen",
    "nineteen",
];
const TENS: [&str; 10] = [
    "", "", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety",
];
const SCALES: [&str; 7] = [
    "",
    "thousand",
    "million",
    "billion",
    "trillion",
    "quadrillion",
    "quintillion",
];

fn push_below_thousand(n: u64, out: &mut Vec<String>) {
    let (h, rest) = (n / 100, n % 100);
    if h > 0 {
        out.push(ONES[h as usize].to_string());
        out.push("hundred".to_string());
    }
    if rest >= 20 {
        out.push(TENS[(rest / 10) as usize].to_string());
        if rest % 10 > 0 {
            out.push(ONES[(rest % 10) as usize].to_string());
        }
    } else if rest > 0 || h == 0 {
        out.push(ONES[rest as usize].to_string());
    }
}

/// Cardinal number words: 1250 → "one thousand two hundred fifty".
pub fn cardinal(n: u64) -> Vec<String> {
    if n == 0 {
        return vec!["zero".to_string()];
    }
    let mut groups = Vec::new();
    let mut m = n;
    while m > 0 {
        groups.push(m % 1000);
        m /= 1000;
    }
    let mut out = Vec::new();
    for (scale, &g) in groups.iter().enumerate().rev() {
        if g == 0 {
            continue;
        }
        push_below_thousand(g, &mut out);
        if scale > 0 {
            out.push(SCALES[scale].to_string());
        }
    }
    out
}

/// A year read the usual way: 2019 → "twenty nineteen", 1905 → "nineteen oh five",
/// 1900 → "nineteen hundred", 2005 → "two thousand five".
pub fn year(n: u64) -> Vec<String> {
    let (hi, lo) = (n / 100, n % 100);
    if !(10..100).contains(&hi) || (n % 1000 < 10 && hi % 10 == 0) {
        return cardinal(n);
    }
    let mut out = cardinal(hi);
    match lo {
        0 => out.push("hundred".to_string()),
        1..=9 => {
            out.push("oh".to_string());
            out.push(ONES[lo as usize].to_string());
        }
        _ => out.extend(cardinal(lo)),
    }
    out
}

/// The ordinal form of a cardinal's last word: "twenty two" → "twenty second".
fn ordinalize(mut words: Vec<String>) -> Vec<String> {
    if let Some(last) = words.pop() {
        let ord = match last.as_str() {
            "one" => "first".to_string(),
            "two" => "second".to_string(),
            "three" => "third".to_string(),
            "five" => "fifth".to_string(),
            "eight" => "eighth".to_string(),
            "nine" => "ninth".to_string(),
            "twelve" => "twelfth".to_string(),
            w if w.ends_with('y') => format!("{}ieth", &w[..w.len() - 1]),
            w => format!("{w}th"),
        };
        words.push(ord);
    }
    words
}

/// The plural of a number's last word, for decades: "nineteen ninety" → "nineteen nineties".
fn pluralize(mut words: Vec<String>) -> Vec<String> {
    if let Some(last) = words.pop() {
        let plural = match last.as_str() {
            "six" => "sixes".to_string(),
            w if w.ends_with('y') => format!("{}ies", &w[..w.len() - 1]),
            w => format!("{w}s"),
        };
        words.push(plural);
    }
    words
}

fn digits_each(digits: &str) -> Vec<String> {
    digits
        .bytes()
        .map(|b| ONES[(b - b'0') as usize].to_string())
        .collect()
}

/// Parses "1,250" / "1250" into an integer; `None` for misplaced commas or overflow.
fn parse_integer(s: &str) -> Option<u64> {
    if s.is_empty() || !s.bytes().all(|b| b.is_ascii_digit() || b == b',') {
        return None;
    }
    if s.contains(',') {
        let mut parts = s.split(',');
        let first = parts.next()?;
        if first.is_empty() || first.len() > 3 || parts.clone().any(|p| p.len() != 3) {
            return None;
        }
    }
    s.replace(',', "").parse().ok()
}

/// Integer words, with digit-by-digit reading for leading zeros and huge values.
fn integer_words(s: &str) -> Option<Vec<String>> {
    let plain = s.replace(',', "");
    if plain.len() > 1 && plain.starts_with('0') {
        return Some(digits_each(&plain));
    }
    match parse_integer(s) {
        Some(n) => Some(cardinal(n)),
        None if !s.contains(',')
            && plain.bytes().all(|b| b.is_ascii_digit())
            && !plain.is_empty() =>
        {
            Some(digits_each(&plain))
        }
        None => None,
    }
}

/// "3.14" → "three point one four"; integers as cardinals (or years when `as_year`).
fn decimal_words(s: &str, as_year: bool) -> Option<Vec<String>> {
    match s.split_once('.') {
        Some((int, frac)) => {
            if frac.is_empty() || !frac.bytes().all(|b| b.is_ascii_digit()) {
                return None;
            }
            let mut out = if int.is_empty() {
                vec!["zero".to_string()]
            } else {
                integer_words(int)?
            };
            out.push("point".to_string());
            out.extend(digits_each(frac));
            Some(out)
        }
        None => {
            if as_year && !s.contains(',') && s.len() == 4 {
                let n = parse_integer(s)?;
                if (1100..2100).contains(&n) {
                    return Some(year(n));
                }
            }
            integer_words(s)
        }
    }
}

fn currency_names(
    symbol: char,
) -> Option<(&'static str, &'static str, &'static str, &'static str)> {
    match symbol {
        '$' => Some(("dollar", "dollars", "cent", "cents")),
        '€' => Some(("euro", "euros", "cent", "cents")),
        '£' => Some(("pound", "pounds", "penny", "pence")),
        '¥' => Some(("yen", "yen", "", "")),
        _ => None,
    }
}

fn currency_words(symbol: char, amount: &str) -> Option<Vec<String>> {
    let (one, many, sub_one, sub_many) = currency_names(symbol)?;
    let unit = |n: u64| if n == 1 { one } else { many };
    if let Some((int, frac)) = amount.split_once('.') {
        if frac.len() == 2 && !sub_one.is_empty() && frac.bytes().all(|b| b.is_ascii_digit()) {
            let whole = if int.is_empty() {
                0
            } else {
                parse_integer(int)?
            };
            let cents: u64 = frac.parse().ok()?;
            let mut out = Vec::new();
            if whole > 0 || cents == 0 {
                out.extend(cardinal(whole));
                out.push(unit(whole).to_string());
            }
            if cents > 0 {
                out.extend(cardinal(cents));
                out.push(if cents == 1 { sub_one } else { sub_many }.to_string());
            }
            return Some(out);
        }
        let mut out = decimal_words(amount, false)?;
        out.push(many.to_string());
        return Some(out);
    }
    let n = parse_integer(amount);
    let mut out = integer_words(amount)?;
    out.push(unit(n.unwrap_or(2)).to_string());
    Some(out)
}

/// Spells out a numeric token, or `None` when it is not one.
pub fn spell_number(token: &str) -> Option<Vec<String>> {
    let t = token.trim();
    if !t.bytes().any(|b| b.is_ascii_digit()) {
        return None;
    }
    let (sign, t) = match t.strip_prefix(['-', '−']) {
        Some(rest) => (Some("minus"), rest),
        None => (None, t.strip_prefix('+').unwrap_or(t)),
    };
    let mut words = spell_unsigned(t)?;
    if let Some(s) = sign {
        words.insert(0, s.to_string());
    }
    Some(words)
}

fn spell_unsigned(t: &str) -> Option<Vec<String>> {
    let mut chars = t.chars();
    if let Some(c) = chars.next() {
        if currency_names(c).is_some() {
            return currency_words(c, chars.as_str());
        }
    }
    if let Some(num) = t.strip_suffix('%') {
        let mut out = decimal_words(num, false)?;
        out.push("percent".to_string());
        return Some(out);
    }
    if let Some((h, m)) = t.split_once(':') {
        return clock_words(h, m);
    }
    let lower = t.to_ascii_lowercase();
    for suffix in ["st", "nd", "rd", "th"] {
        if let Some(num) = lower.strip_suffix(suffix) {
            if num.bytes().all(|b| b.is_ascii_digit() || b == b',') {
                return Some(ordinalize(integer_words(num)?));
            }
        }
    }
    if let Some(num) = lower.strip_suffix('s').map(|n| n.trim_end_matches('\'')) {
        let num = num.trim_start_matches(['\'', '’']);
        if num.len() >= 2 && num.bytes().all(|b| b.is_ascii_digit()) && num.ends_with('0') {
            return Some(pluralize(decimal_words(num, true)?));
        }
    }
    decimal_words(t, true)
}

/// "10:30" → "ten thirty", "10:05" → "ten oh five", "10:00" → "ten o'clock".
fn clock_words(h: &str, m: &str) -> Option<Vec<String>> {
    let hour: u64 = h.parse().ok()?;
    if h.is_empty() || m.len() != 2 || hour > 24 {
        return None;
    }
    let minute: u64 = m.parse().ok()?;
    if minute > 59 {
        return None;
    }
    let mut out = cardinal(hour);
    match minute {
        0 => out.push("o'clock".to_string()),
        1..=9 => {
            out.push("oh".to_string());
            out.push(ONES[minute as usize].to_string());
        }
        _ => out.extend(cardinal(minute)),
    }
    Some(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    fn say(t: &str) -> String {
        spell_number(t).map(|w| w.join(" ")).unwrap_or_default()
    }

    #[test]
    fn cardinals() {
        assert_eq!(say("0"), "zero");
        assert_eq!(say("7"), "seven");
        assert_eq!(say("42"), "forty two");
        assert_eq!(say("100"), "one hundred");
        assert_eq!(say("1,250"), "one thousand two hundred fifty");
        assert_eq!(say("1000"), "one thousand");
        assert_eq!(say("3000000"), "three million");
        assert_eq!(say("1,000,001"), "one million one");
        assert_eq!(say("-5"), "minus five");
        assert_eq!(say("007"), "zero zero seven");
    }

    #[test]
    fn years_decades_and_times() {
        assert_eq!(say("2019"), "twenty nineteen");
        assert_eq!(say("1905"), "nineteen oh five");
        assert_eq!(say("1900"), "nineteen hundred");
        assert_eq!(say("2000"), "two thousand");
        assert_eq!(say("2005"), "two thousand five");
        assert_eq!(say("2010"), "twenty ten");
        assert_eq!(say("1990s"), "nineteen nineties");
        assert_eq!(say("'80s"), "eighties");
        assert_eq!(say("10:30"), "ten thirty");
        assert_eq!(say("9:05"), "nine oh five");
        assert_eq!(say("10:00"), "ten o'clock");
    }

    #[test]
    fn ordinals_decimals_percent_currency() {
        assert_eq!(say("3rd"), "third");
        assert_eq!(say("1st"), "first");
        assert_eq!(say("22nd"), "twenty second");
        assert_eq!(say("12th"), "twelfth");
        assert_eq!(say("20th"), "twentieth");
        assert_eq!(say("100th"), "one hundredth");
        assert_eq!(say("3.14"), "three point one four");
        assert_eq!(say("50%"), "fifty percent");
        assert_eq!(say("$5"), "five dollars");
        assert_eq!(say("$1"), "one dollar");
        assert_eq!(say("$5.50"), "five dollars fifty cents");
        assert_eq!(say("$0.99"), "ninety nine cents");
        assert_eq!(say("$1,250"), "one thousand two hundred fifty dollars");
        assert_eq!(say("€1.01"), "one euro one cent");
        assert_eq!(say("£20"), "twenty pounds");
    }

    #[test]
    fn non_numbers_are_none() {
        for t in ["hello", "", "1,25", "12:3", "$", "3.x", "25:99"] {
            assert_eq!(spell_number(t), None, "{t}");
        }
    }
}
