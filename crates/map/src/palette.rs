//! The colour names the system speaks: the simulator draws people in these colours, scenario
//! files may only use these names, and the perception service names measured colours with the
//! same list (its perceptual palette lives with its model).

/// `(name, sRGB)` for every colour a scenario may use. Hair colours share the list.
pub const PALETTE: &[(&str, [u8; 3])] = &[
    ("white", [236, 236, 232]),
    ("black", [28, 28, 30]),
    ("gray", [128, 128, 128]),
    ("red", [200, 30, 35]),
    ("orange", [240, 130, 20]),
    ("yellow", [240, 210, 40]),
    ("green", [40, 150, 60]),
    ("blue", [35, 80, 190]),
    ("navy", [25, 35, 90]),
    ("purple", [120, 50, 150]),
    ("pink", [240, 150, 180]),
    ("brown", [110, 70, 40]),
    ("beige", [215, 195, 160]),
    ("blonde", [225, 195, 120]),
];

/// Synonyms accepted on input, mapped to palette names.
const ALIASES: &[(&str, &str)] = &[("grey", "gray"), ("blond", "blonde"), ("silver", "gray"), ("violet", "purple")];

/// The sRGB value of a colour name (case-insensitive, aliases accepted).
pub fn rgb(name: &str) -> Option<[u8; 3]> {
    let n = canonical(name)?;
    PALETTE.iter().find(|(p, _)| *p == n).map(|(_, c)| *c)
}

/// The palette name for `name`, resolving aliases.
pub fn canonical(name: &str) -> Option<&'static str> {
    let lower = name.trim().to_lowercase();
    let lower = ALIASES.iter().find(|(a, _)| *a == lower).map(|(_, c)| (*c).to_owned()).unwrap_or(lower);
    PALETTE.iter().map(|(p, _)| *p).find(|p| *p == lower)
}

/// Every palette name.
pub fn names() -> Vec<&'static str> {
    PALETTE.iter().map(|(n, _)| *n).collect()
}
