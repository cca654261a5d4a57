//! One rounding rule for a value with its standard uncertainty, used by the console and the
//! command line alike: the uncertainty with two significant digits, the value rounded to the
//! same decimal place (`2642.000 +- 0.096`, `0.05865 +- 0.00015`), in exponent form when the
//! value is below 1e-3 (and its uncertainty too) or from 1e5 in magnitude (`4.030e-4 +- 2.1e-6`).

/// `value +- sd` with the digits `sd` supports (see the module). A non-finite value or
/// uncertainty, or a negative uncertainty, gives `n/a`; a zero uncertainty gives the value with
/// four significant digits and `+- 0`.
pub fn format_pm(value: f64, sd: f64) -> String {
    if !value.is_finite() || !sd.is_finite() || sd < 0.0 {
        return "n/a".into();
    }
    if sd == 0.0 {
        return format!("{} +- 0", crate::model::profile::approx(value));
    }
    // Two significant digits of sd: `m` in 10..=99 times 10^place.
    let mut e = sd.log10().floor() as i32;
    let mut m = (sd / pow10(e - 1)).round();
    if m >= 100.0 {
        e += 1;
        m = (sd / pow10(e - 1)).round();
    }
    if m < 10.0 {
        // log10 rounded a power of ten down a decade.
        e -= 1;
        m = (sd / pow10(e - 1)).round();
    }
    let place = e - 1;
    let a = value.abs();
    let rounded = (value / pow10(place)).round() * pow10(place) + 0.0;
    // A small value with a large uncertainty reads better as a plain decimal.
    if (a < 1e-3 && sd < 1e-3) || a >= 1e5 {
        let sd_s = format!("{:.1}e{}", m / 10.0, e);
        if rounded == 0.0 {
            return format!("0e{place} +- {sd_s}");
        }
        let mut ev = rounded.abs().log10().floor() as i32;
        let decimals = |ev: i32| (ev - place).max(0) as usize;
        let mut mant = rounded / pow10(ev);
        if format!("{:.*}", decimals(ev), mant.abs()).starts_with("10") {
            ev += 1;
            mant = rounded / pow10(ev);
        }
        format!("{:.*}e{ev} +- {sd_s}", decimals(ev), mant)
    } else {
        let decimals = (-place).max(0) as usize;
        format!("{rounded:.decimals$} +- {:.decimals$}", m * pow10(place))
    }
}

fn pow10(e: i32) -> f64 {
    10f64.powi(e)
}

#[cfg(test)]
mod tests {
    use super::format_pm;

    #[test]
    fn two_digits_of_the_uncertainty() {
        assert_eq!(format_pm(2642.0312, 0.09564), "2642.031 +- 0.096");
        assert_eq!(format_pm(2.0003, 0.000271), "2.00030 +- 0.00027");
        assert_eq!(format_pm(0.058651, 0.000153), "0.05865 +- 0.00015");
        assert_eq!(format_pm(0.02472, 0.00038), "0.02472 +- 0.00038");
        assert_eq!(format_pm(10.213, 0.05), "10.213 +- 0.050");
        assert_eq!(format_pm(2642.0, 96.4), "2642 +- 96");
        assert_eq!(format_pm(2642.0, 963.0), "2640 +- 960");
        assert_eq!(format_pm(-0.3, 0.012), "-0.300 +- 0.012");
    }

    #[test]
    fn rounding_that_crosses_a_decade() {
        assert_eq!(format_pm(1.23456, 0.0996), "1.23 +- 0.10");
        assert_eq!(format_pm(1.23456, 0.1), "1.23 +- 0.10");
        assert_eq!(format_pm(1.23456, 0.001), "1.2346 +- 0.0010");
        assert_eq!(format_pm(9.9996e-4, 1.0e-7), "9.9996e-4 +- 1.0e-7");
        assert_eq!(format_pm(9.99996e-4, 1.0e-7), "1.00000e-3 +- 1.0e-7");
    }

    #[test]
    fn exponent_form_for_small_and_large_values() {
        assert_eq!(format_pm(4.03e-4, 2.1e-6), "4.030e-4 +- 2.1e-6");
        assert_eq!(format_pm(2.5e5, 3100.0), "2.500e5 +- 3.1e3");
        assert_eq!(format_pm(4e-4, 2.1e-6), "4.000e-4 +- 2.1e-6");
        assert_eq!(format_pm(4e-9, 2.1e-7), "0e-8 +- 2.1e-7");
        assert_eq!(format_pm(4e-4, 2.1e-3), "0.0004 +- 0.0021");
        assert_eq!(format_pm(-4.03e-4, 2.1e-6), "-4.030e-4 +- 2.1e-6");
    }

    #[test]
    fn no_nan_and_no_negative_zero() {
        assert_eq!(format_pm(f64::NAN, 0.1), "n/a");
        assert_eq!(format_pm(1.0, f64::NAN), "n/a");
        assert_eq!(format_pm(f64::INFINITY, 0.1), "n/a");
        assert_eq!(format_pm(1.0, -0.1), "n/a");
        assert_eq!(format_pm(-0.0001, 0.012), "0.000 +- 0.012");
        assert_eq!(format_pm(2.0, 0.0), "2 +- 0");
    }
}
