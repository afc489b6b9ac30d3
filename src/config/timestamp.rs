//! RFC 3339 UTC timestamps (`2026-01-01T00:00:00Z`) to and from ns since
//! the Unix epoch: the run's `start_time`, which puts a log's message times
//! on a real timeline. Hand-written (a days-from-civil conversion) to need no
//! date crate; UTC only, no leap seconds (as Unix time and MCAP).

/// Earliest year accepted: times are ns since 1970 in a `u64`.
pub const MIN_YEAR: i64 = 1970;
/// Latest year accepted (u64 ns reach 2554; a log is not dated further).
pub const MAX_YEAR: i64 = 2500;

/// The accepted form, for error messages.
pub const EXPECTED: &str = "an RFC 3339 UTC timestamp `YYYY-MM-DDTHH:MM:SS[.fraction]Z` (offset `Z` or \
     `+00:00`, at most 9 fraction digits, years 1970 to 2500), e.g. `2026-01-01T00:00:00Z`";

/// Days from 1970-01-01 to the proleptic Gregorian date `y-m-d` (negative
/// before it); H. Hinnant's `days_from_civil`.
pub fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400; // [0, 399]
    let m = i64::from(m);
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + i64::from(d) - 1; // [0, 365]
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy; // [0, 146096]
    era * 146_097 + doe - 719_468
}

/// The inverse of [`days_from_civil`]: (year, month, day).
pub fn civil_from_days(z: i64) -> (i64, u32, u32) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    (
        if m <= 2 {
            yoe + era * 400 + 1
        } else {
            yoe + era * 400
        },
        m,
        d,
    )
}

fn is_leap(y: i64) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

fn days_in_month(y: i64, m: u32) -> u32 {
    match m {
        2 if is_leap(y) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Parses `YYYY-MM-DDTHH:MM:SS[.f{1,9}](Z|+00:00)` (`T` or `t`, `Z` or `z`)
/// to ns since 1970-01-01T00:00:00Z. Anything else (another offset, no
/// offset, a date that does not exist, second 60, a year outside
/// [`MIN_YEAR`]..=[`MAX_YEAR`]) is an error saying what is wrong.
pub fn parse_rfc3339_utc(s: &str) -> Result<u64, String> {
    let b = s.as_bytes();
    let digits = |r: std::ops::Range<usize>| -> Result<u32, String> {
        let part = b.get(r).ok_or("too short")?;
        if !part.iter().all(u8::is_ascii_digit) {
            return Err(format!(
                "`{}` is not a number",
                String::from_utf8_lossy(part)
            ));
        }
        Ok(part.iter().fold(0, |a, &c| a * 10 + u32::from(c - b'0')))
    };
    let sep = |i: usize, want: &[u8]| -> Result<(), String> {
        match b.get(i) {
            Some(c) if want.contains(c) => Ok(()),
            _ => Err(format!(
                "expected `{}` at character {}",
                want[0] as char,
                i + 1
            )),
        }
    };
    let year = i64::from(digits(0..4)?);
    sep(4, b"-")?;
    let month = digits(5..7)?;
    sep(7, b"-")?;
    let day = digits(8..10)?;
    sep(10, b"Tt")?;
    let hour = digits(11..13)?;
    sep(13, b":")?;
    let minute = digits(14..16)?;
    sep(16, b":")?;
    let second = digits(17..19)?;
    let mut i = 19;
    let mut nanos = 0u64;
    if b.get(i) == Some(&b'.') {
        let start = i + 1;
        let mut end = start;
        while b.get(end).is_some_and(u8::is_ascii_digit) {
            end += 1;
        }
        let n = end - start;
        if n == 0 || n > 9 {
            return Err(format!("{n} fraction digits (1 to 9 accepted)"));
        }
        let f = u64::from(digits(start..end)?);
        nanos = f * 10u64.pow((9 - n) as u32);
        i = end;
    }
    match &s[i.min(s.len())..] {
        "Z" | "z" | "+00:00" => {}
        "" => return Err("no UTC offset".into()),
        rest => return Err(format!("offset `{rest}` is not UTC")),
    }
    if !(MIN_YEAR..=MAX_YEAR).contains(&year) {
        return Err(format!("year {year} outside {MIN_YEAR} to {MAX_YEAR}"));
    }
    if !(1..=12).contains(&month) {
        return Err(format!("month {month}"));
    }
    if !(1..=days_in_month(year, month)).contains(&day) {
        return Err(format!("day {day} of {year}-{month:02}"));
    }
    if hour > 23 || minute > 59 || second > 59 {
        return Err(format!("time {hour:02}:{minute:02}:{second:02}"));
    }
    let days = days_from_civil(year, month, day);
    let secs = days * 86_400 + i64::from(hour * 3600 + minute * 60 + second);
    // (years 1970..=2500: non-negative and far inside u64 ns)
    Ok(secs as u64 * 1_000_000_000 + nanos)
}

/// `ns` since the epoch as RFC 3339 UTC, with the fraction only when not
/// whole seconds (9 digits then): the inverse of [`parse_rfc3339_utc`].
pub fn format_rfc3339_utc(ns: u64) -> String {
    let secs = (ns / 1_000_000_000) as i64;
    let frac = ns % 1_000_000_000;
    let (y, m, d) = civil_from_days(secs.div_euclid(86_400));
    let sod = secs.rem_euclid(86_400);
    let hms = format!("{:02}:{:02}:{:02}", sod / 3600, sod / 60 % 60, sod % 60);
    if frac == 0 {
        format!("{y:04}-{m:02}-{d:02}T{hms}Z")
    } else {
        format!("{y:04}-{m:02}-{d:02}T{hms}.{frac:09}Z")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    #[test]
    fn known_epoch_values() {
        // Unix times from independent sources (date -u -d ... +%s)
        let cases = [
            ("1970-01-01T00:00:00Z", 0),
            ("2000-01-01T00:00:00Z", 946_684_800),
            ("2000-02-29T00:00:00Z", 951_782_400),
            ("2001-09-09T01:46:40Z", 1_000_000_000),
            ("2024-02-29T00:00:00Z", 1_709_164_800),
            ("2024-03-01T00:00:00Z", 1_709_251_200),
            ("2026-01-01T00:00:00Z", 1_767_225_600),
            ("2038-01-19T03:14:07Z", 2_147_483_647),
            ("2100-03-01T00:00:00Z", 4_107_542_400),
        ];
        for (text, secs) in cases {
            assert_eq!(parse_rfc3339_utc(text), Ok(secs * S), "{text}");
            assert_eq!(format_rfc3339_utc(secs * S), text);
        }
        // 2024 is a leap year: Feb 29 is one day after Feb 28
        let d28 = parse_rfc3339_utc("2024-02-28T00:00:00Z").unwrap();
        let d29 = parse_rfc3339_utc("2024-02-29T00:00:00Z").unwrap();
        assert_eq!(d29 - d28, 86_400 * S);
    }

    #[test]
    fn fractions_and_offsets() {
        let base = 1_767_225_600 * S;
        assert_eq!(
            parse_rfc3339_utc("2026-01-01T00:00:00.5Z"),
            Ok(base + S / 2)
        );
        assert_eq!(
            parse_rfc3339_utc("2026-01-01T00:00:00.123456789+00:00"),
            Ok(base + 123_456_789)
        );
        assert_eq!(parse_rfc3339_utc("2026-01-01t00:00:00z"), Ok(base));
        assert_eq!(
            format_rfc3339_utc(base + 1),
            "2026-01-01T00:00:00.000000001Z"
        );
        assert_eq!(
            parse_rfc3339_utc(&format_rfc3339_utc(base + 123_456_789)),
            Ok(base + 123_456_789)
        );
    }

    #[test]
    fn day_numbers_round_trip() {
        for z in (-800_000..800_000).step_by(997) {
            let (y, m, d) = civil_from_days(z);
            assert_eq!(days_from_civil(y, m, d), z);
            assert!(d >= 1 && d <= days_in_month(y, m));
        }
    }

    #[test]
    fn rejects_other_forms() {
        for bad in [
            "",
            "2026-01-01",
            "2026-01-01T00:00:00",
            "2026-01-01T00:00:00+01:00",
            "2026-01-01T00:00:00-00:00",
            "2026-01-01 00:00:00Z",
            "2026-1-01T00:00:00Z",
            "2026-01-01T00:00:00.Z",
            "2026-01-01T00:00:00.1234567891Z",
            "2023-02-29T00:00:00Z",
            "2026-13-01T00:00:00Z",
            "2026-01-01T24:00:00Z",
            "2026-01-01T23:59:60Z",
            "1969-12-31T23:59:59Z",
            "2501-01-01T00:00:00Z",
            "2026-01-01T00:00:00Zjunk",
            "+2026-01-01T00:00:00Z",
            "now",
            "2026-01-é1T00:00:00Z",
        ] {
            assert!(parse_rfc3339_utc(bad).is_err(), "{bad:?} accepted");
        }
    }
}
