//! What every chart shares: the font, and tick labels with the decimals an axis needs.
use plotters::prelude::*;
use std::sync::OnceLock;

/// Registers a system TrueType font for plotters' `ab_glyph` text (once); false when none of
/// the usual DejaVu/Liberation paths exists, in which case charts are drawn without text.
pub fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        const PATHS: [&str; 3] = [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/truetype/liberation2/LiberationSans-Regular.ttf",
            "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        ];
        PATHS.iter().find_map(|p| std::fs::read(p).ok()).is_some_and(|bytes| {
            // plotters keeps registered fonts for the life of the process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
        })
    })
}

/// Axis labels for an axis spanning `span`: as many decimals as its ~10 ticks need to differ
/// (none from a span of 100 up; the arm's fine-tuning curves span about 2, so 1), so that
/// neighbouring ticks never print alike.
pub fn tick_label(span: f64) -> impl Fn(&f64) -> String {
    let step = span.abs() / 10.0;
    let decimals = if step.is_finite() && step > 0.0 { (-step.log10()).ceil().clamp(0.0, 6.0) as usize } else { 0 };
    move |v: &f64| format!("{v:.decimals$}")
}

/// An axis range that every chart can draw: `lo..hi` of the data, made finite (values are
/// clamped to ±1e300) and at least a millionth of its magnitude wide (a range narrower than its
/// values' precision has ticks closer than one ulp, and the tick search never ends); data
/// without a finite range gets `fallback`.
pub fn axis_range(lo: f64, hi: f64, fallback: (f64, f64)) -> (f64, f64) {
    const LIMIT: f64 = 1e300;
    if !(lo.is_finite() || hi.is_finite()) || lo > hi || lo.is_nan() || hi.is_nan() {
        return fallback;
    }
    let (lo, hi) = (lo.clamp(-LIMIT, LIMIT), hi.clamp(-LIMIT, LIMIT));
    let min_span = 1e-6 * lo.abs().max(hi.abs());
    if hi - lo >= min_span && hi > lo {
        return (lo, hi);
    }
    let (mid, half) = (0.5 * lo + 0.5 * hi, (0.5 * min_span).max(0.5 * (fallback.1 - fallback.0)).max(1e-300));
    (mid - half, mid + half)
}

#[cfg(test)]
mod tests {
    use super::tick_label;

    #[test]
    fn axis_ranges_are_finite_and_wide_enough_to_draw() {
        use super::axis_range;
        assert_eq!(axis_range(1.0, 3.0, (0.0, 1.0)), (1.0, 3.0));
        assert_eq!(axis_range(f64::INFINITY, f64::NEG_INFINITY, (0.0, 1.0)), (0.0, 1.0));
        for (lo, hi) in [(1.7e308, 1.7e308), (-f64::MAX, f64::MAX), (5.0, 5.0), (0.0, 0.0), (1e300, f64::INFINITY)] {
            let (a, b) = axis_range(lo, hi, (0.0, 1.0));
            assert!(a.is_finite() && b.is_finite() && b > a && (b - a).is_finite(), "{lo} {hi}: {a} {b}");
            assert!(b - a >= 1e-6 * a.abs().max(b.abs()) * 0.999, "{lo} {hi}: {a} {b}");
        }
    }

    #[test]
    fn tick_labels_have_the_decimals_their_span_needs() {
        assert_eq!(tick_label(7000.0)(&6543.21), "6543");
        assert_eq!(tick_label(100.0)(&-12.34), "-12");
        assert_eq!(tick_label(2.6)(&-1.25), "-1.2");
        assert_eq!(tick_label(0.3)(&0.125), "0.12");
        assert_eq!(tick_label(0.0)(&3.7), "4");
        assert_eq!(tick_label(f64::NAN)(&3.7), "4");
    }
}
