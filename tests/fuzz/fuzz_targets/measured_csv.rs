//! Fuzz the measurement CSV reader: any bytes give points (and the weighed charge and other conditions'
//! powers, if rows give them) or an error naming the line, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(m) = grist::discovery::measured::parse_csv(text, std::path::Path::new("fuzz.csv")) {
        for p in &m.points {
            assert!(p.rev_per_s.is_finite() && p.rev_per_s > 0.0 && p.std_w > 0.0 && p.power_w.is_finite());
        }
        if let Some(c) = m.mass {
            assert!(c.mass_kg.is_finite() && c.mass_kg > 0.0 && c.std_kg.is_finite() && c.std_kg > 0.0);
        }
        for c in &m.conditions {
            assert!(c.power_w.is_finite() && c.std_w.is_finite() && c.std_w > 0.0);
            assert!(m.points.iter().any(|p| p.rev_per_s == c.rev_per_s), "a condition's speed is a measured one");
        }
    }
});
