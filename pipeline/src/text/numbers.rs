//! Numbers in text output, with the precision that matters: the fewest significant digits
//! (from [`MIN_DIGITS`] to [`MAX_DIGITS`]) at which the numbers shown together — a value and
//! its bounds — stay distinguishable, so `0.940917`, not `0.9409170000000123`, and
//! `0.9954589 (converged in [0.9954588, 0.9954590])` where six digits would make the bounds
//! equal. Numbers that agree to [`MAX_DIGITS`] are shown as equal, with [`MIN_DIGITS`]
//! (`0.2 (converged in [0.2, 0.2])` for bounds 1e-16 apart). Where the digits tell bounds
//! apart they are rounded outwards (a lower bound down, an upper bound up), so the printed
//! interval contains the proven one. JSON keeps full precision; this is for text only.

/// The fewest significant digits a number is shown with.
pub const MIN_DIGITS: usize = 6;
/// The most: numbers still equal at this many digits are shown as equal, with
/// [`MIN_DIGITS`] (further digits would be float noise).
pub const MAX_DIGITS: usize = 9;

/// How a number is rounded to the digits shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Round {
    /// To the nearest (a value).
    Nearest,
    /// Towards −∞ (a lower bound).
    Down,
    /// Towards +∞ (an upper bound).
    Up,
}

/// The texts of numbers shown together: each `(x, rounding)` with the fewest significant
/// digits, from [`MIN_DIGITS`] to [`MAX_DIGITS`], at which numbers that differ print
/// differently (rounded to the nearest), or failing that at which at least the smallest and
/// the largest do; then rounded as asked. When no such count exists they agree to
/// [`MAX_DIGITS`] and print, rounded to the nearest, with [`MIN_DIGITS`]. A number that
/// differs from one of `against` (printed elsewhere: the threshold a value is compared with)
/// always prints differently from it, with up to 17 digits if need be, so that `0.05` never
/// shows for a value that violates `<= 0.05`. Trailing zeros are dropped (`0.01`, not
/// `0.0100000`; fractions shown together keep equal decimals); `inf`, `-inf` and `NaN` print
/// as such.
pub fn numbers(values: &[(f64, Round)], against: &[f64]) -> Vec<String> {
    let near = |x: f64, d: usize| significant(x, d, Round::Nearest);
    let apart = |d: usize| {
        values.iter().enumerate().all(|(i, &(x, _))| values.iter().skip(i + 1).all(|&(y, _)| x == y || near(x, d) != near(y, d)))
    };
    let (lo, hi) = values.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(x, _)| (a.min(x), b.max(x)));
    let extremes = |d: usize| near(lo, d) != near(hi, d);
    let off_threshold = |d: usize| values.iter().all(|&(x, _)| against.iter().all(|&a| x == a || near(x, d) != near(a, d)));
    let range = || MIN_DIGITS..=MAX_DIGITS;
    let digits = range()
        .find(|&d| apart(d) && off_threshold(d))
        .or_else(|| range().find(|&d| extremes(d) && off_threshold(d)))
        .or_else(|| (MIN_DIGITS..=17).find(|&d| off_threshold(d)).filter(|&d| d > MAX_DIGITS));
    let texts: Vec<String> = match digits {
        Some(d) => values.iter().map(|&(x, r)| significant(x, d, r)).collect(),
        None => values.iter().map(|&(x, _)| near(x, MIN_DIGITS)).collect(),
    };
    trim_zeros(texts)
}

/// One number on its own: [`numbers`] of `x` alone, rounded to the nearest.
pub fn number(x: f64) -> String {
    numbers(&[(x, Round::Nearest)], &[]).pop().unwrap_or_default()
}

/// `x` with `d` significant digits, rounded as `r`: fixed notation for magnitudes from 1e-4
/// to 1e15, scientific otherwise.
fn significant(x: f64, d: usize, r: Round) -> String {
    if x.is_nan() {
        return "NaN".into();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.into();
    }
    if x == 0.0 {
        return "0".into();
    }
    let d = d.clamp(1, 17);
    let sci = format!("{:.*e}", d - 1, x.abs());
    let (mantissa, exp) = sci.split_once('e').unwrap_or((&sci, "0"));
    let mut digits: u64 = mantissa.replace('.', "").parse().unwrap_or(0);
    let mut exp: i32 = exp.parse().unwrap_or(0);
    let shown = sci.parse::<f64>().unwrap_or(x.abs());
    // Directed rounding on the magnitude: away from zero when the shown number must not be
    // smaller in magnitude, towards zero when it must not be larger.
    let negative = x < 0.0;
    let away = match r {
        Round::Nearest => None,
        Round::Up => Some(!negative),
        Round::Down => Some(negative),
    };
    let top = 10u64.pow(u32::try_from(d).unwrap_or(17));
    match away {
        Some(true) if shown < x.abs() => {
            digits += 1;
            if digits == top {
                digits = top / 10;
                exp += 1;
            }
        }
        Some(false) if shown > x.abs() => {
            if digits == top / 10 {
                digits = top - 1;
                exp -= 1;
            } else {
                digits -= 1;
            }
        }
        _ => {}
    }
    let body = decimal(&digits.to_string(), exp);
    if negative {
        format!("-{body}")
    } else {
        body
    }
}

/// The decimal `0.DIGITS × 10^(exp + 1)`, i.e. `D.IGITS e exp`, in fixed or scientific form.
fn decimal(digits: &str, exp: i32) -> String {
    if !(-4..15).contains(&exp) {
        let (first, rest) = digits.split_at(1.min(digits.len()));
        return if rest.is_empty() { format!("{first}e{exp}") } else { format!("{first}.{rest}e{exp}") };
    }
    if exp < 0 {
        let zeros = "0".repeat(usize::try_from(-exp - 1).unwrap_or(0));
        return format!("0.{zeros}{digits}");
    }
    let int_len = usize::try_from(exp + 1).unwrap_or(0);
    if digits.len() <= int_len {
        format!("{digits}{}", "0".repeat(int_len - digits.len()))
    } else {
        let (int, frac) = digits.split_at(int_len);
        format!("{int}.{frac}")
    }
}

/// Drop trailing fractional zeros (`0.0100000` → `0.01`, `10.0000` → `10`), then give the
/// numbers that keep a fraction the same number of decimals where they had them
/// (`0.9954590` beside `0.9954588`, not `0.995459`). Scientific mantissas are trimmed alone.
fn trim_zeros(texts: Vec<String>) -> Vec<String> {
    let fixed = |t: &str| t.contains('.') && !t.contains('e');
    let decimals = |t: &str| t.split_once('.').map_or(0, |(_, f)| f.len());
    let trimmed: Vec<(String, usize)> = texts
        .into_iter()
        .map(|t| {
            if fixed(&t) {
                let had = decimals(&t);
                (t.trim_end_matches('0').trim_end_matches('.').to_string(), had)
            } else if let Some((m, e)) = t.split_once('e') {
                let m = if m.contains('.') { m.trim_end_matches('0').trim_end_matches('.') } else { m };
                (format!("{m}e{e}"), 0)
            } else {
                (t, 0)
            }
        })
        .collect();
    let widest = trimmed.iter().filter(|(t, _)| fixed(t)).map(|(t, _)| decimals(t)).max().unwrap_or(0);
    trimmed
        .into_iter()
        .map(|(t, had)| {
            let pad = if fixed(&t) { widest.min(had).saturating_sub(decimals(&t)) } else { 0 };
            format!("{t}{}", "0".repeat(pad))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_noise_is_dropped_and_exact_values_are_short() {
        assert_eq!(number(0.9409170000000123), "0.940917");
        assert_eq!(number(0.01), "0.01");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(1.0), "1");
        assert_eq!(number(30.0), "30");
        assert_eq!(number(-2.5), "-2.5");
        assert_eq!(number(1.5e-7), "1.5e-7");
        assert_eq!(number(f64::INFINITY), "inf");
    }

    #[test]
    fn bounds_get_the_digits_that_tell_them_apart() {
        let q = [(0.9954588915, Round::Nearest), (0.995458815, Round::Down), (0.995458968, Round::Up)];
        assert_eq!(numbers(&q, &[]), ["0.9954589", "0.9954588", "0.9954590"]);
        // Equal to the most digits shown: shown as equal, with the fewest.
        let q = [(1.1111111111111112, Round::Nearest), (1.111111111111111, Round::Down), (1.1111111111111114, Round::Up)];
        assert_eq!(numbers(&q, &[]), ["1.11111", "1.11111", "1.11111"]);
        let q = [(0.2, Round::Nearest), (0.19999999999999996, Round::Down), (0.20000000000000004, Round::Up)];
        assert_eq!(numbers(&q, &[]), ["0.2", "0.2", "0.2"]);
        // Exact: one number.
        let q = [(0.25, Round::Nearest), (0.25, Round::Down), (0.25, Round::Up)];
        assert_eq!(numbers(&q, &[]), ["0.25", "0.25", "0.25"]);
        // Integers stay integers; fractions share their decimals.
        assert_eq!(numbers(&[(0.5, Round::Down), (10.0, Round::Up)], &[]), ["0.5", "10"]);
        assert_eq!(numbers(&[(0.5, Round::Down), (0.25, Round::Up)], &[]), ["0.50", "0.25"]);
    }

    #[test]
    fn a_threshold_is_told_apart_from_the_value() {
        assert_eq!(numbers(&[(0.0500000001, Round::Nearest)], &[0.05]), ["0.0500000001"]);
        assert_eq!(numbers(&[(0.05, Round::Nearest)], &[0.05]), ["0.05"]);
        // Beyond the usual digits only when the threshold needs it.
        assert_eq!(numbers(&[(0.05000000000001, Round::Nearest)], &[0.05]), ["0.05000000000001"]);
        let straddle = [(0.19999999999999996, Round::Down), (0.20000000000000004, Round::Up)];
        assert_eq!(numbers(&straddle, &[0.2]), ["0.19999999999999996", "0.20000000000000004"]);
        assert_eq!(numbers(&straddle, &[]), ["0.2", "0.2"]);
    }

    #[test]
    fn outward_rounding_contains_the_bounds() {
        for &(x, d) in &[(0.123456789, 6), (0.999999999, 6), (-0.123456789, 6), (123456.7891, 6), (1e-5 * 1.234567, 6)] {
            let lo: f64 = significant(x, d, Round::Down).parse().unwrap();
            let hi: f64 = significant(x, d, Round::Up).parse().unwrap();
            assert!(lo <= x && x <= hi, "{x}: [{lo}, {hi}]");
        }
        assert_eq!(significant(0.999999999, 6, Round::Up), "1.00000");
        assert_eq!(significant(0.999999999, 6, Round::Down), "0.999999");
        assert_eq!(significant(0.1, 6, Round::Down), "0.100000");
    }

    /// Against the numbers themselves, on many random intervals: the texts keep the order, a
    /// lower bound never prints above the proven one nor an upper below it unless the three
    /// agree to `MAX_DIGITS`, and distinct texts never need more than `MAX_DIGITS` digits.
    #[test]
    fn texts_keep_order_and_contain_the_bounds() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..20_000 {
            let scale = 10f64.powi((next() * 12.0) as i32 - 6);
            let lo = next() * scale;
            let hi = lo + next() * scale * 10f64.powi(-((next() * 12.0) as i32));
            let v = 0.5 * (lo + hi);
            let t = numbers(&[(v, Round::Nearest), (lo, Round::Down), (hi, Round::Up)], &[]);
            let p: Vec<f64> = t.iter().map(|s| s.parse().unwrap()).collect();
            assert!(p[1] <= p[0] && p[0] <= p[2], "{lo} {v} {hi}: {t:?}");
            let agree = significant(lo, MAX_DIGITS, Round::Nearest) == significant(hi, MAX_DIGITS, Round::Nearest);
            if !agree {
                assert!(p[1] <= lo && hi <= p[2], "{lo} {hi}: {t:?}");
                assert!(t[1] != t[2], "{lo} {hi}: {t:?}");
            }
        }
    }
}
