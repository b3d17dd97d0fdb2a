//! Fuzz the measurement CSV reader: any bytes give points (and the weighed charge, if a row gives it) or an
//! error naming the line, never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok((points, mass)) = grist::discovery::measured::parse_csv(text, std::path::Path::new("fuzz.csv")) {
        for p in points {
            assert!(p.rev_per_s.is_finite() && p.rev_per_s > 0.0 && p.std_w > 0.0 && p.power_w.is_finite());
        }
        if let Some(m) = mass {
            assert!(m.mass_kg.is_finite() && m.mass_kg > 0.0 && m.std_kg.is_finite() && m.std_kg > 0.0);
        }
    }
});
