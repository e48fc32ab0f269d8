//! Naming colours the way people do, in a perceptual space.
//!
//! Pixels are converted from sRGB to CIE L*a*b* (D65) and then to lightness L, chroma C and hue h
//! (LCh). A pixel is *achromatic* when its chroma is low (C < 12, or C < 18 when very dark or very
//! light) and is named black / gray / white by lightness; otherwise it is named by hue angle, with
//! lightness splitting orange from brown and pink from red/purple. The palette:
//!
//! | name   | rule (L 0-100, C, hue degrees)                                  |
//! |--------|------------------------------------------------------------------|
//! | black  | achromatic, L < 28                                               |
//! | gray   | achromatic, 28 ≤ L < 78                                          |
//! | white  | achromatic, L ≥ 78                                               |
//! | red    | hue ≥ 345 or < 20 with L < 55; hue 20-45 with L < 62             |
//! | pink   | hue ≥ 345 or < 20 with L ≥ 55; hue 20-45 with L ≥ 62; 305-345 L ≥ 60 |
//! | orange | hue 45-75, L ≥ 55, C ≥ 25                                        |
//! | brown  | hue 20-45 dark and dull (L < 40, C < 35); 45-75 with L < 55 or C < 25; 75-95 with L < 55 |
//! | beige  | hue 45-110, C < 30, L ≥ 70                                       |
//! | yellow | hue 75-110, L ≥ 55                                               |
//! | green  | hue 110-200 (and dark 95-110)                                    |
//! | blue   | hue 200-305                                                      |
//! | purple | hue 305-345, L < 60                                              |
//!
//! Hair uses its own, narrower vocabulary ([`hair_name`]): black, brown, blonde, gray, white, red.

/// A colour in LCh (from CIE L*a*b*, D65).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lch {
    pub l: f32,
    pub c: f32,
    /// Hue, degrees in [0, 360).
    pub h: f32,
}

fn srgb_to_linear_exact(v: u8) -> f32 {
    let c = f32::from(v) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// sRGB decoding is a fixed curve over 256 values: look it up instead of calling `powf`.
fn srgb_to_linear(v: u8) -> f32 {
    static LUT: std::sync::OnceLock<[f32; 256]> = std::sync::OnceLock::new();
    LUT.get_or_init(|| std::array::from_fn(|i| srgb_to_linear_exact(i as u8)))[usize::from(v)]
}

fn lab_f(t: f32) -> f32 {
    if t > 0.008856 {
        t.cbrt()
    } else {
        7.787 * t + 16.0 / 116.0
    }
}

/// sRGB → L*a*b*.
pub fn lab(rgb: [u8; 3]) -> [f32; 3] {
    let [r, g, b] = rgb.map(srgb_to_linear);
    let x = (0.4124 * r + 0.3576 * g + 0.1805 * b) / 0.95047;
    let y = 0.2126 * r + 0.7152 * g + 0.0722 * b;
    let z = (0.0193 * r + 0.1192 * g + 0.9505 * b) / 1.08883;
    let (fx, fy, fz) = (lab_f(x), lab_f(y), lab_f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// L*a*b* → LCh.
pub fn lch_of_lab([l, a, b]: [f32; 3]) -> Lch {
    let mut h = b.atan2(a).to_degrees();
    if h < 0.0 {
        h += 360.0;
    }
    Lch { l, c: a.hypot(b), h }
}

/// sRGB → LCh.
pub fn lch(rgb: [u8; 3]) -> Lch {
    lch_of_lab(lab(rgb))
}

/// Garment colour names, in palette order.
pub const GARMENT_COLOURS: [&str; 12] =
    ["black", "gray", "white", "red", "pink", "orange", "brown", "beige", "yellow", "green", "blue", "purple"];

/// Navy: pixels darker than this L* ...
///
/// Chosen on the dev photos (C* from 6 to 15, L* from 25 to 45; dev balanced accuracy 0.880 →
/// 0.895) and then measured on dev2, never tuned on: 0.803 → 0.822 (docs/perception.md).
pub const NAVY_MAX_L: f32 = 25.0;
/// ... with at least this chroma at a blue hue (230-300°) are blue, not black.
pub const NAVY_MIN_C: f32 = 8.0;

/// The garment colour name of one pixel.
pub fn garment_name(p: Lch) -> &'static str {
    // Dark blue (navy) fabric photographs dark with a weak but clearly blue tint, which the
    // achromatic test below would call black.
    if p.l < NAVY_MAX_L && p.c >= NAVY_MIN_C && (230.0..300.0).contains(&p.h) {
        return "blue";
    }
    let achromatic_limit = if p.l < 20.0 || p.l > 85.0 { 18.0 } else { 12.0 };
    if p.c < achromatic_limit {
        return if p.l < 28.0 {
            "black"
        } else if p.l < 78.0 {
            "gray"
        } else {
            "white"
        };
    }
    let h = p.h;
    if !(20.0..345.0).contains(&h) {
        return if p.l >= 55.0 { "pink" } else { "red" };
    }
    if h < 45.0 {
        if p.l < 40.0 && p.c < 35.0 {
            return "brown";
        }
        return if p.l >= 62.0 { "pink" } else { "red" };
    }
    if h < 75.0 {
        return if p.c < 30.0 && p.l >= 70.0 {
            "beige"
        } else if p.l < 55.0 || p.c < 25.0 {
            "brown"
        } else {
            "orange"
        };
    }
    if h < 110.0 {
        return if p.l < 55.0 {
            if h < 95.0 {
                "brown"
            } else {
                "green"
            }
        } else if p.c < 30.0 && p.l >= 70.0 {
            "beige"
        } else {
            "yellow"
        };
    }
    if h < 200.0 {
        return "green";
    }
    if h < 305.0 {
        return "blue";
    }
    if p.l >= 60.0 {
        "pink"
    } else {
        "purple"
    }
}

/// Hair colour names.
pub const HAIR_COLOURS: [&str; 6] = ["black", "brown", "blonde", "gray", "white", "red"];

/// The hair colour name of one pixel.
pub fn hair_name(p: Lch) -> &'static str {
    if p.l < 22.0 {
        return "black";
    }
    let warm = (15.0..100.0).contains(&p.h);
    if p.c < 9.0 || (!warm && p.c < 16.0) {
        return if p.l > 80.0 {
            "white"
        } else if p.l < 30.0 {
            "black"
        } else {
            "gray"
        };
    }
    if warm && p.c > 30.0 && p.h < 45.0 && p.l < 60.0 {
        return "red";
    }
    if p.l >= 52.0 && warm {
        return "blonde";
    }
    "brown"
}

/// Colours people treat as close enough to count half (a navy shirt is still "blue").
pub fn related(a: &str, b: &str) -> bool {
    let pairs = [
        ("gray", "white"),
        ("gray", "black"),
        ("beige", "white"),
        ("beige", "brown"),
        ("beige", "yellow"),
        ("brown", "orange"),
        ("brown", "red"),
        ("red", "pink"),
        ("red", "orange"),
        ("pink", "purple"),
        ("purple", "blue"),
        ("orange", "yellow"),
        ("blonde", "brown"),
        ("gray", "white"),
    ];
    pairs.iter().any(|&(x, y)| (x == a && y == b) || (x == b && y == a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn palette_colours_name_themselves() {
        for (name, rgb) in socrates_map::palette::PALETTE {
            let n = garment_name(lch(*rgb));
            let ok = n == *name
                || (*name == "navy" && n == "blue")
                || (*name == "blonde" && (n == "beige" || n == "yellow"));
            assert!(ok, "{name} {rgb:?} named {n} ({:?})", lch(*rgb));
        }
    }

    #[test]
    fn dark_navy_is_blue_and_neutral_or_warm_darks_stay_black() {
        // A navy jumper in shade: L* 11, C* 11 at 283° (black before the navy rule).
        assert_eq!(garment_name(lch([25, 30, 45])), "blue");
        assert_eq!(garment_name(lch([20, 25, 50])), "blue");
        // Black cloth with a faint cool cast (C* 3), and a dark brown (53°), are not blue.
        assert_eq!(garment_name(lch([30, 30, 34])), "black");
        assert_eq!(garment_name(lch([18, 18, 22])), "black");
        assert_ne!(garment_name(lch([40, 30, 25])), "blue");
        // Lighter greys with a blue cast are still grey: the rule is for the dark end only.
        assert_eq!(garment_name(lch([100, 104, 112])), "gray");
    }

    #[test]
    fn hair_names_cover_the_usual_colours() {
        assert_eq!(hair_name(lch([20, 18, 18])), "black");
        assert_eq!(hair_name(lch([95, 65, 40])), "brown");
        assert_eq!(hair_name(lch([215, 185, 120])), "blonde");
        assert_eq!(hair_name(lch([150, 150, 150])), "gray");
        assert_eq!(hair_name(lch([235, 235, 235])), "white");
        assert_eq!(hair_name(lch([160, 60, 30])), "red");
    }
}
