//! Decimal number parsing for BVH text, correctly rounded.
//!
//! The fast path is Clinger's: a decimal with at most 19 digits whose integer mantissa is
//! at most 2^53 and whose power of ten is at most 22 in magnitude is one exact integer
//! times or divided by one exact power of ten, a single correctly rounded IEEE operation.
//! Everything else goes to the standard library's (also correctly rounded) parser.

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// The value of a decimal token such as `-12.5`, `.0083333` or `1.5e-3`; `None` when the
/// token is not a number. Non-finite results (`nan`, `inf`, `1e999`) are returned as they
/// parse: the caller decides what to do with them.
#[inline]
#[must_use]
pub fn parse_f64(token: &[u8]) -> Option<f64> {
    fast(token).or_else(|| std::str::from_utf8(token).ok()?.parse().ok())
}

#[inline]
fn fast(token: &[u8]) -> Option<f64> {
    fast_prefix(token, 0)
        .filter(|(_, end)| *end == token.len())
        .map(|(v, _)| v)
}

/// Clinger's fast path on the number that starts at `src[i]`: its value and the position
/// just past it, or `None` when the fast path does not apply (the caller then finds the
/// token's end and calls [`parse_f64`]). It stops at the first byte that cannot continue
/// the number; the caller checks that a delimiter follows.
#[inline(always)]
pub fn fast_prefix(src: &[u8], i: usize) -> Option<(f64, usize)> {
    fast_parts(src, i).map(|(m, e, end)| (scaled(m, e), end))
}

/// [`fast_prefix`] before its last step: the signed integer mantissa (exact in an f64),
/// the power of ten to scale it by (-22..=22, [`scaled`]) and the position past the
/// number. The reader checks the rows it does not keep with it: no division.
#[inline(always)]
pub fn fast_parts(src: &[u8], mut i: usize) -> Option<(f64, i32, usize)> {
    let negative = sign(src, &mut i);
    let mut mantissa: u64 = 0;
    let start = i;
    while i < src.len() && src[i].is_ascii_digit() {
        mantissa = mantissa
            .wrapping_mul(10)
            .wrapping_add(u64::from(src[i] - b'0'));
        i += 1;
    }
    let mut digits = i - start;
    let mut exponent: i32 = 0;
    if i < src.len() && src[i] == b'.' {
        i += 1;
        let fraction = i;
        while i < src.len() && src[i].is_ascii_digit() {
            mantissa = mantissa
                .wrapping_mul(10)
                .wrapping_add(u64::from(src[i] - b'0'));
            i += 1;
        }
        digits += i - fraction;
        exponent = -((i - fraction) as i32);
    }
    if digits == 0 || digits > 19 {
        return None;
    }
    if matches!(src.get(i), Some(b'e' | b'E')) {
        i += 1;
        let negative_exp = sign(src, &mut i);
        let start = i;
        let mut e: i32 = 0;
        while let Some(d) = src.get(i).map(|b| b.wrapping_sub(b'0')).filter(|d| *d < 10) {
            e = e * 10 + i32::from(d);
            i += 1;
            if i - start > 4 {
                return None;
            }
        }
        if i == start {
            return None;
        }
        exponent += if negative_exp { -e } else { e };
    }
    if mantissa > 1 << 53 || !(-22..=22).contains(&exponent) {
        return None;
    }
    let m = mantissa as f64;
    Some((if negative { -m } else { m }, exponent, i))
}

/// `m` times ten to `exponent` (-22..=22): an exact mantissa times or divided by an exact
/// power of ten, one correctly rounded operation.
#[inline(always)]
#[must_use]
pub fn scaled(m: f64, exponent: i32) -> f64 {
    if exponent < 0 {
        m / POW10[exponent.unsigned_abs() as usize]
    } else {
        m * POW10[exponent as usize]
    }
}

/// Skips an optional `+` or `-` at `src[*i]`; whether it was `-`.
#[inline(always)]
fn sign(src: &[u8], i: &mut usize) -> bool {
    match src.get(*i) {
        Some(b'-') => {
            *i += 1;
            true
        }
        Some(b'+') => {
            *i += 1;
            false
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agrees_with_std() {
        let cases = [
            "0",
            "-0",
            "1",
            "-12.345678",
            ".0083333",
            "0.016666666666666666",
            "1e-3",
            "1.5E+2",
            "+7",
            "123456789012345678",
            "1234567890123456789012",
            "9007199254740993",
            "0.1",
            "2.2250738585072014e-308",
            "4.9e-324",
            "1.7976931348623157e308",
            "1.",
            "-.5",
            "3.14159265358979323846264338327950288",
        ];
        for c in cases {
            let expected: f64 = c.parse().unwrap();
            assert_eq!(
                parse_f64(c.as_bytes()).unwrap().to_bits(),
                expected.to_bits(),
                "{c}"
            );
        }
    }

    #[test]
    fn rejects_what_is_not_a_number() {
        for c in [
            "", "-", ".", "e5", "1e", "1.2.3", "--1", "1x", "0x10", "1e+",
        ] {
            assert_eq!(parse_f64(c.as_bytes()), None, "{c}");
        }
        assert!(parse_f64(b"nan").unwrap().is_nan());
        assert!(parse_f64(b"1e999").unwrap().is_infinite());
    }

    proptest::proptest! {
        /// Numbers of every digit count, followed by the rest of a row, parse as the
        /// standard library parses them: on the fast path where it applies, and in full.
        #[test]
        fn digits_of_any_count_in_a_row_agree_with_std(
            negative: bool,
            int in "[0-9]{0,21}",
            fraction in proptest::option::of("[0-9]{0,21}"),
            exponent in proptest::option::of(-30i32..30),
            after in "[ \t\r\n]?[-0-9.]{0,9}",
        ) {
            let mut token = format!("{}{int}", if negative { "-" } else { "" });
            if let Some(f) = &fraction {
                token += &format!(".{f}");
            }
            if let Some(e) = exponent {
                token += &format!("e{e}");
            }
            let row = format!("{token} {after}");
            let expected: Option<f64> = token.parse().ok();
            let got = fast_prefix(row.as_bytes(), 0);
            if let Some((v, end)) = got {
                proptest::prop_assert_eq!(end, token.len());
                proptest::prop_assert_eq!(Some(v.to_bits()), expected.map(f64::to_bits), "{}", token);
            }
            proptest::prop_assert_eq!(
                parse_f64(token.as_bytes()).map(f64::to_bits),
                expected.map(f64::to_bits),
                "{}", token
            );
        }
    }
}
