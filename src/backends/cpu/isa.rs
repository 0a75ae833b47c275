//! Which vector width the CPU backend runs, chosen once per process from
//! what the CPU supports (`is_x86_feature_detected!`), or forced with
//! `--lanes`. A plain `cargo build` carries every width: each has its own
//! `#[target_feature]` entry point (in [`super::pack`]), so the binary uses
//! AVX-512 where the CPU has it and still runs where it has not.

use std::fmt;

/// An instruction set and its f64 lanes, widest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Isa {
    /// AVX-512F: 8 lanes (x86_64).
    Avx512,
    /// AVX2 with FMA: 4 lanes (x86_64; FMA is enabled but never used, so
    /// results equal every other width's).
    Avx2,
    /// NEON, every aarch64's baseline: 2 lanes.
    Neon,
    /// One design at a time: the f64 reference itself.
    Scalar,
}

impl Isa {
    /// Designs side by side in one register.
    pub fn lanes(self) -> usize {
        match self {
            Isa::Avx512 => 8,
            Isa::Avx2 => 4,
            Isa::Neon => 2,
            Isa::Scalar => 1,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "AVX-512F",
            Isa::Avx2 => "AVX2+FMA",
            Isa::Neon => "NEON",
            Isa::Scalar => "scalar",
        }
    }

    /// Every width this CPU runs, widest first.
    pub fn supported() -> Vec<Isa> {
        let mut all = Vec::new();
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                all.push(Isa::Avx512);
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                all.push(Isa::Avx2);
            }
        }
        #[cfg(target_arch = "aarch64")]
        all.push(Isa::Neon);
        all.push(Isa::Scalar);
        all
    }

    /// The widest this CPU runs.
    pub fn widest() -> Isa {
        Isa::supported()[0]
    }

    /// The instruction set for `--lanes lanes`, or why this CPU cannot.
    pub fn for_lanes(lanes: usize) -> Result<Isa, String> {
        Self::pick(lanes, &Self::supported())
    }

    fn pick(lanes: usize, supported: &[Isa]) -> Result<Isa, String> {
        if let Some(&isa) = supported.iter().find(|i| i.lanes() == lanes) {
            return Ok(isa);
        }
        let offered = supported
            .iter()
            .map(|i| format!("{} ({})", i.lanes(), i.name()))
            .collect::<Vec<_>>()
            .join(", ");
        let why = match lanes {
            8 => "8 lanes need AVX-512F, which this CPU lacks".to_string(),
            4 => "4 lanes need AVX2 and FMA, which this CPU lacks".to_string(),
            2 => "2 lanes are NEON's (aarch64); on x86_64 the widths are 8, 4 and 1".to_string(),
            _ => format!("{lanes} is not a lane width"),
        };
        Err(format!(
            "--lanes {lanes}: {why}; this CPU runs --lanes auto or {offered}"
        ))
    }
}

impl fmt::Display for Isa {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} × {} lanes", self.name(), self.lanes())
    }
}

/// `--lanes auto|1|2|4|8`: the widest this CPU runs, or a width it runs.
pub fn parse_lanes(s: &str) -> Result<Isa, String> {
    match s.trim() {
        "auto" => Ok(Isa::widest()),
        w => match w.parse::<usize>() {
            Ok(n) => Isa::for_lanes(n),
            Err(_) => Err(format!("--lanes must be auto, 1, 2, 4 or 8, not {s:?}")),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_width_the_cpu_lacks_names_what_it_has() {
        let avx2_only = [Isa::Avx2, Isa::Scalar];
        let e = Isa::pick(8, &avx2_only).unwrap_err();
        assert!(
            e.contains("AVX-512F") && e.contains("4 (AVX2+FMA), 1 (scalar)"),
            "{e}"
        );
        let e = Isa::pick(3, &avx2_only).unwrap_err();
        assert!(e.contains("3 is not a lane width"), "{e}");
        assert_eq!(Isa::pick(4, &avx2_only), Ok(Isa::Avx2));
        assert!(Isa::pick(4, &[Isa::Scalar]).is_err());
        assert!(parse_lanes("wide")
            .unwrap_err()
            .contains("auto, 1, 2, 4 or 8"));
        assert_eq!(parse_lanes("1"), Ok(Isa::Scalar));
        assert_eq!(parse_lanes("auto"), Ok(Isa::widest()));
    }
}
