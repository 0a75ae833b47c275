//! The signals `[experiment] signals` may name: what each measures, the
//! column it is read from, its unit, and which actuator has it.
//!
//! Per-joint signals carry the joint index right after the quantity, as the
//! joint angles do (`phi1`, column `phi1_deg`): `lm1_right` is joint 1's
//! right muscle length, read from column `lm1_right_mm`. The muscle length
//! runs from the muscle's anchor to the muscle–spring junction, the spring
//! length from the junction to the spring's anchor: the points a tracker
//! such as Kinovea follows on the module.

use crate::model::Actuator;
use crate::scenario::gait::Layout;

/// The sides of a joint in [`crate::model::chain::SIDES`]'s order: right
/// (s = +1) at index 0, left (s = −1) at 1.
pub const SIDE_NAMES: [&str; 2] = ["right", "left"];

/// Signal kinds a fit can match, with their file unit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Joint j's angle φj (deg).
    Joint(usize),
    /// Forward speed v_t (mm/s).
    Speed,
    /// The centre of mass's path (mm, or px in a pixel record): compared
    /// after the best transform of the simulated path into the record's
    /// frame (`com_frame`, [`super::frame`]).
    Com,
    /// Joint j's muscle length on a side (index into [`SIDE_NAMES`]), mm:
    /// anchor to junction. Both actuators have it.
    Muscle(usize, usize),
    /// Joint j's spring length on a side, mm: junction to anchor,
    /// `ls0 + T/k` while the chain is taut.
    Spring(usize, usize),
    /// Joint j's muscle gauge pressure on a side (kPa): pneumatic only.
    Pressure(usize, usize),
}

/// Makes a per-side kind from the joint and the side.
type PerSide = fn(usize, usize) -> Kind;

/// The per-side quantities: name prefix, column unit suffix, kind.
const PER_SIDE: [(&str, &str, PerSide); 3] = [
    ("lm", "mm", Kind::Muscle),
    ("ls", "mm", Kind::Spring),
    ("p", "kpa", Kind::Pressure),
];

impl Kind {
    /// The kind a signal name stands for, for a robot of `joints` joints
    /// driven by `actuator`; Err says why the name is refused.
    pub fn parse(name: &str, joints: usize, actuator: Actuator) -> Result<Self, String> {
        match name {
            "vt" => return Ok(Kind::Speed),
            "com" => return Ok(Kind::Com),
            _ => {}
        }
        let joint = |text: &str| -> Result<usize, String> {
            match text.parse::<usize>() {
                Ok(j) if (1..=joints).contains(&j) => Ok(j),
                _ => Err(format!(
                    "signal `{name}` names joint {text}, and the robot has {}",
                    if joints == 1 {
                        "one joint, 1".to_string()
                    } else {
                        format!("joints 1 to {joints}")
                    }
                )),
            }
        };
        if let Some(rest) = name.strip_prefix("phi") {
            if !rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()) {
                return joint(rest).map(Kind::Joint);
            }
        }
        for (prefix, _, make) in PER_SIDE {
            let Some(rest) = name.strip_prefix(prefix) else {
                continue;
            };
            let digits = rest.bytes().take_while(u8::is_ascii_digit).count();
            let (j, tail) = rest.split_at(digits);
            let Some(side) = tail.strip_prefix('_') else {
                continue;
            };
            if j.is_empty() {
                // `lm_right`: the spelling, without the joint.
                if SIDE_NAMES.contains(&side) {
                    return Err(format!(
                        "signal `{name}` names no joint: write the joint's index after `{prefix}`, as in `{prefix}1_{side}` (joint 1), like the angles' `phi1`"
                    ));
                }
                continue;
            }
            let j = joint(j)?;
            let s = SIDE_NAMES.iter().position(|n| *n == side).ok_or_else(|| {
                format!(
                    "unknown side `{side}` in signal `{name}`: a joint's sides are `right` and `left` (`{prefix}{j}_right`, `{prefix}{j}_left`)"
                )
            })?;
            let kind = make(j, s);
            if kind.pneumatic_only() && actuator != Actuator::Pneumatic {
                return Err(format!(
                    "signal `{name}` is a muscle's pressure, which only the pneumatic actuator has, and this scenario's actuator is \"{}\": set `[actuator] kind = \"pneumatic\"` or leave the signal out",
                    actuator.name()
                ));
            }
            return Ok(kind);
        }
        Err(format!(
            "unknown signal `{name}`; the signals are {}",
            Self::names(joints, actuator)
        ))
    }

    /// The names a robot of `joints` joints with `actuator` has, for messages.
    pub fn names(joints: usize, actuator: Actuator) -> String {
        let j = if joints == 1 {
            "1".to_string()
        } else {
            format!("1…{joints}")
        };
        let mut out = String::from(
            "phiJ (deg), vt (mm/s), com (mm), lmJ_right, lmJ_left (muscle lengths, mm), lsJ_right, lsJ_left (spring lengths, mm)",
        );
        if actuator == Actuator::Pneumatic {
            out += ", pJ_right, pJ_left (muscle gauge pressures, kPa)";
        } else {
            out += "; with `[actuator] kind = \"pneumatic\"` also pJ_right, pJ_left (muscle gauge pressures, kPa)";
        }
        out + &format!(", for joint J = {j}")
    }

    /// Every signal a robot of `joints` joints on `actuator` has.
    pub fn all(joints: usize, actuator: Actuator) -> impl Iterator<Item = Kind> {
        let per_joint = (1..=joints).flat_map(move |j| {
            let mut k = vec![Kind::Joint(j)];
            for s in 0..2 {
                k.extend([Kind::Muscle(j, s), Kind::Spring(j, s)]);
                if actuator == Actuator::Pneumatic {
                    k.push(Kind::Pressure(j, s));
                }
            }
            k
        });
        [Kind::Speed, Kind::Com].into_iter().chain(per_joint)
    }

    /// Only the pneumatic actuator has this signal.
    pub fn pneumatic_only(self) -> bool {
        matches!(self, Kind::Pressure(..))
    }

    /// Residuals per sample: the centre of mass gives x and y.
    pub fn components(self) -> usize {
        if self == Kind::Com {
            2
        } else {
            1
        }
    }

    /// The unit residuals and misfits are stated in.
    pub fn unit(self) -> &'static str {
        match self {
            Kind::Joint(_) => "deg",
            Kind::Speed => "mm/s",
            Kind::Com | Kind::Muscle(..) | Kind::Spring(..) => "mm",
            Kind::Pressure(..) => "kPa",
        }
    }

    /// The unit as a column-name suffix (`residuals.csv`).
    pub fn unit_suffix(self) -> &'static str {
        match self {
            Kind::Speed => "mm_s",
            Kind::Pressure(..) => "kpa",
            other => other.unit(),
        }
    }

    /// Whether the file gives it in its length unit (`length_unit`).
    pub fn is_length(self) -> bool {
        matches!(
            self,
            Kind::Speed | Kind::Com | Kind::Muscle(..) | Kind::Spring(..)
        )
    }

    /// The names of the columns it is read from (before `columns` maps
    /// them to the file's headers), lengths in `length` (`mm` or `px`):
    /// `phi1_deg`, `lm1_right_mm`, `p2_left_kpa`, `vt_mm_s`, `cm_x_mm` and
    /// `cm_y_mm` (`cm_x_px` …).
    pub fn columns(self, layout: &Layout, length: &str) -> Vec<String> {
        let side = |prefix: &str, j: usize, s: usize| {
            let unit = PER_SIDE.iter().find(|p| p.0 == prefix).map_or("", |p| p.1);
            let unit = if unit == "mm" { length } else { unit };
            format!("{prefix}{j}_{}_{unit}", SIDE_NAMES[s])
        };
        match self {
            Kind::Joint(j) => vec![layout.joint_name(j)],
            Kind::Speed => vec![format!("vt_{length}_s")],
            Kind::Com => vec![format!("cm_x_{length}"), format!("cm_y_{length}")],
            Kind::Muscle(j, s) => vec![side("lm", j, s)],
            Kind::Spring(j, s) => vec![side("ls", j, s)],
            Kind::Pressure(j, s) => vec![side("p", j, s)],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_joint_names_parse_to_their_joint_and_side() {
        let air = Actuator::Pneumatic;
        assert_eq!(Kind::parse("phi2", 3, air), Ok(Kind::Joint(2)));
        assert_eq!(Kind::parse("lm1_right", 3, air), Ok(Kind::Muscle(1, 0)));
        assert_eq!(Kind::parse("ls3_left", 3, air), Ok(Kind::Spring(3, 1)));
        assert_eq!(Kind::parse("p2_left", 3, air), Ok(Kind::Pressure(2, 1)));
        assert_eq!(Kind::parse("vt", 3, air), Ok(Kind::Speed));
        let layout = Layout {
            time_unit: "s",
            angle_unit: "deg",
            columns: Vec::new(),
        };
        assert_eq!(Kind::Muscle(1, 0).columns(&layout, "mm"), ["lm1_right_mm"]);
        assert_eq!(Kind::Spring(2, 1).columns(&layout, "mm"), ["ls2_left_mm"]);
        assert_eq!(Kind::Pressure(1, 1).columns(&layout, "mm"), ["p1_left_kpa"]);
        assert_eq!(Kind::Com.columns(&layout, "px"), ["cm_x_px", "cm_y_px"]);
        assert_eq!(Kind::Speed.columns(&layout, "px"), ["vt_px_s"]);
        assert_eq!(Kind::Muscle(2, 0).columns(&layout, "px"), ["lm2_right_px"]);
    }

    #[test]
    fn bad_names_say_what_is_wrong() {
        let (pd, air) = (Actuator::Pd, Actuator::Pneumatic);
        let err = |name: &str, a| Kind::parse(name, 1, a).unwrap_err();
        assert!(err("lm1_up", air).contains("unknown side `up`"));
        assert!(err("lm_right", air).contains("names no joint"));
        assert!(err("ls2_left", air).contains("names joint 2, and the robot has one joint"));
        assert!(err("p1_right", pd).contains("only the pneumatic actuator has"));
        assert!(err("phi0", pd).contains("names joint 0"));
        assert!(err("lm1", pd).starts_with("unknown signal `lm1`"));
        assert!(err("speed", pd).starts_with("unknown signal `speed`"));
        // Lengths exist in both modes.
        assert_eq!(Kind::parse("lm1_left", 1, pd), Ok(Kind::Muscle(1, 1)));
    }
}
