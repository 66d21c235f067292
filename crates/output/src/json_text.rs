//! Writing JSON text straight into a reused `String`: fixed-point numbers (rounded to the
//! precision a viewer needs, e.g. centimetres) and escaped strings. Used by the recording
//! (`recording.rs`) and the report streams (`replay.rs`), where building `serde_json::Value`
//! trees per message was most of what `--record` cost.

use std::fmt::Write as _;

/// Powers of ten for the supported precisions.
const SCALES: [u64; 7] = [1, 10, 100, 1_000, 10_000, 100_000, 1_000_000];

/// Appends `value` rounded to `decimals` (at most 6) decimal places, without trailing zeros.
/// A non-finite value is written as `0` (JSON has no NaN; viewers want a number).
pub fn push_fixed(out: &mut String, value: f64, decimals: usize) {
    let decimals = decimals.min(SCALES.len() - 1);
    let scale = SCALES[decimals];
    let scaled = (value * scale as f64).round();
    if !scaled.is_finite() || scaled.abs() >= 9.0e15 {
        // Out of the exact integer range of f64 (or not a number): plain formatting.
        if value.is_finite() {
            let _ = write!(out, "{value}");
        } else {
            out.push('0');
        }
        return;
    }
    let scaled = scaled as i64;
    if scaled < 0 {
        out.push('-');
    }
    let magnitude = scaled.unsigned_abs();
    push_digits(out, magnitude / scale, 0);
    let mut fraction = magnitude % scale;
    if fraction == 0 {
        return;
    }
    let mut digits = decimals;
    while fraction.is_multiple_of(10) {
        fraction /= 10;
        digits -= 1;
    }
    out.push('.');
    push_digits(out, fraction, digits);
}

/// Appends the decimal digits of `value`, zero-padded to at least `width` (no `core::fmt`: this
/// is the recording's innermost loop).
fn push_digits(out: &mut String, mut value: u64, width: usize) {
    let mut digits = [0u8; 20];
    let mut len = 0;
    while value > 0 || len < width.max(1) {
        digits[digits.len() - 1 - len] = b'0' + (value % 10) as u8;
        value /= 10;
        len += 1;
    }
    for &digit in &digits[digits.len() - len..] {
        out.push(char::from(digit));
    }
}

/// Appends `text` as a JSON string literal.
pub fn push_str(out: &mut String, text: &str) {
    out.push('"');
    for c in text.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            // So the text can sit inside an HTML <script> element (no "</script>" in it).
            '<' => out.push_str("\\u003c"),
            c if (c as u32) < 0x20 => {
                let _ = write!(out, "\\u{:04x}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(value: f64, decimals: usize, expected: &str) {
        let mut out = String::new();
        push_fixed(&mut out, value, decimals);
        assert_eq!(out, expected, "{value} to {decimals} decimals");
        if value.is_finite() {
            let back: f64 = out.parse().unwrap();
            assert!((back - value).abs() <= 0.5 / SCALES[decimals] as f64 + 1e-9 * value.abs());
        }
    }

    #[test]
    fn fixed_point_numbers_are_rounded_and_trimmed() {
        check(0.0, 2, "0");
        check(-0.001, 2, "0");
        check(12.345, 2, "12.35");
        check(-12.3, 2, "-12.3");
        check(1.05, 3, "1.05");
        check(0.007, 2, "0.01");
        check(-0.07, 2, "-0.07");
        check(1234.0, 0, "1234");
        check(f64::NAN, 2, "0");
        let mut huge = String::new();
        push_fixed(&mut huge, 1e300, 2);
        assert_eq!(huge.parse::<f64>().unwrap(), 1e300);
    }

    #[test]
    fn strings_are_escaped() {
        let mut out = String::new();
        push_str(&mut out, "a \"b\"\\\n\u{1}</");
        assert_eq!(out, r#""a \"b\"\\\n\u0001\u003c/""#);
        assert!(serde_json::from_str::<String>(&out).is_ok());
    }
}
