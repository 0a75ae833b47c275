//! The camera's frame. A tracker writes the centre of mass in its own
//! coordinates: an origin somewhere in the picture, axes along the image,
//! often in pixels. The fit compares the measured path with the simulated
//! one after the best transform of the simulated path (model frame, mm) into
//! the record's frame, solved in closed form inside the misfit (the 2-D case
//! of Umeyama 1991): a shift, a rigid motion, or a rigid motion with a scale
//! (pixels per mm). The simulated path is moved, not the measured one, so
//! that the residuals stay in the record's unit and its noise is the
//! record's own.

/// Which transform takes the model's frame to the record's (`com_frame`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// A translation only: the record's axes are the model's.
    Shift,
    /// Rotation and translation (the default): a camera looking straight
    /// down, its axes at any angle to the robot's start heading.
    Rigid,
    /// Rotation, translation and a scale (record units per mm): a record in
    /// pixels whose calibration is unknown.
    Scaled,
}

impl FrameKind {
    /// The names `com_frame` takes, in [`FrameKind::ALL`]'s order.
    pub const NAMES: [&'static str; 3] = ["shift", "rigid", "scaled"];
    pub const ALL: [FrameKind; 3] = [FrameKind::Shift, FrameKind::Rigid, FrameKind::Scaled];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    pub fn parse(name: &str) -> Option<Self> {
        Self::NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| Self::ALL[i])
    }

    /// Constants fitted per centre-of-mass signal: they count against the
    /// noise's degrees of freedom.
    pub fn parameters(self) -> usize {
        match self {
            FrameKind::Shift => 2,
            FrameKind::Rigid => 3,
            FrameKind::Scaled => 4,
        }
    }
}

/// `record = scale · R(rotation) · model + shift`: the model's point (mm)
/// in the record's frame and unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// The angle of the model's x axis (the robot's start heading) in the
    /// record's frame, rad, counter-clockwise.
    pub rotation: f64,
    /// Record units per model mm (1 unless fitted).
    pub scale: f64,
    /// Where the model's origin lies in the record's frame (record units).
    pub shift: [f64; 2],
}

impl Transform {
    pub const IDENTITY: Transform = Transform {
        rotation: 0.0,
        scale: 1.0,
        shift: [0.0, 0.0],
    };

    /// The model's point `p` (mm) in the record's frame.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.rotation.sin_cos();
        [
            self.scale * (c * p[0] - s * p[1]) + self.shift[0],
            self.scale * (s * p[0] + c * p[1]) + self.shift[1],
        ]
    }

    /// The transform of `kind` that minimises Σ |T(model_i) − record_i|²,
    /// in closed form: with both paths centred on their means (a, b), the
    /// angle is atan2(Σ a×b, Σ a·b) and the scale √((Σa·b)² + (Σa×b)²)/Σ|a|²
    /// (Umeyama's 2-D case; a rotation has no reflection to exclude in 2-D).
    /// A path that does not move (Σ|a|² = 0) leaves rotation 0 and scale 1.
    pub fn fit(kind: FrameKind, model: &[[f64; 2]], record: &[[f64; 2]]) -> Transform {
        let n = model.len().min(record.len()).max(1) as f64;
        let mean = |p: &[[f64; 2]]| {
            let s = p.iter().fold([0.0; 2], |a, q| [a[0] + q[0], a[1] + q[1]]);
            [s[0] / n, s[1] / n]
        };
        let (ma, mb) = (mean(model), mean(record));
        let (mut dot, mut cross, mut norm) = (0.0, 0.0, 0.0);
        for (a, b) in model.iter().zip(record) {
            let a = [a[0] - ma[0], a[1] - ma[1]];
            let b = [b[0] - mb[0], b[1] - mb[1]];
            dot += a[0] * b[0] + a[1] * b[1];
            cross += a[0] * b[1] - a[1] * b[0];
            norm += a[0] * a[0] + a[1] * a[1];
        }
        let rotation = match kind {
            FrameKind::Shift => 0.0,
            _ if norm > 0.0 => cross.atan2(dot),
            _ => 0.0,
        };
        let scale = match kind {
            FrameKind::Scaled if norm > 0.0 => dot.hypot(cross) / norm,
            _ => 1.0,
        };
        let turned = Transform {
            rotation,
            scale,
            shift: [0.0, 0.0],
        }
        .apply(ma);
        Transform {
            rotation,
            scale,
            shift: [mb[0] - turned[0], mb[1] - turned[1]],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path() -> Vec<[f64; 2]> {
        (0..40)
            .map(|i| {
                let t = i as f64 * 0.1;
                [3.0 * t, 0.8 * (2.0 * t).sin()]
            })
            .collect()
    }

    #[test]
    fn a_moved_path_is_found_again_exactly() {
        let truth = Transform {
            rotation: 30f64.to_radians(),
            scale: 3.7,
            shift: [250.0, 140.0],
        };
        let model = path();
        let record: Vec<[f64; 2]> = model.iter().map(|&p| truth.apply(p)).collect();
        let got = Transform::fit(FrameKind::Scaled, &model, &record);
        assert!((got.rotation - truth.rotation).abs() < 1e-12, "{got:?}");
        assert!((got.scale - truth.scale).abs() < 1e-12, "{got:?}");
        for i in 0..2 {
            assert!((got.shift[i] - truth.shift[i]).abs() < 1e-9, "{got:?}");
        }
        // Without the scale the rotation is still exact; the shift is the means'.
        let rigid = Transform::fit(FrameKind::Rigid, &model, &record);
        assert!((rigid.rotation - truth.rotation).abs() < 1e-12);
        assert_eq!(rigid.scale, 1.0);
    }

    #[test]
    fn the_least_squares_transform_beats_its_neighbours() {
        // A noisy record: no nearby transform may fit it better.
        let model = path();
        let record: Vec<[f64; 2]> = model
            .iter()
            .enumerate()
            .map(|(i, &p)| {
                let q = Transform {
                    rotation: -1.1,
                    scale: 1.0,
                    shift: [-5.0, 9.0],
                }
                .apply(p);
                [
                    q[0] + 0.3 * (i as f64 * 1.7).sin(),
                    q[1] + 0.3 * (i as f64 * 2.3).cos(),
                ]
            })
            .collect();
        let ss = |t: &Transform| -> f64 {
            model
                .iter()
                .zip(&record)
                .map(|(&a, b)| {
                    let p = t.apply(a);
                    (p[0] - b[0]).powi(2) + (p[1] - b[1]).powi(2)
                })
                .sum()
        };
        let best = Transform::fit(FrameKind::Rigid, &model, &record);
        for d in [
            [1e-4, 0.0, 0.0],
            [-1e-4, 0.0, 0.0],
            [0.0, 1e-3, 0.0],
            [0.0, 0.0, -1e-3],
        ] {
            let near = Transform {
                rotation: best.rotation + d[0],
                scale: 1.0,
                shift: [best.shift[0] + d[1], best.shift[1] + d[2]],
            };
            assert!(ss(&near) > ss(&best), "{d:?}");
        }
        // A shift alone fits worse than the rotation it ignores.
        assert!(ss(&Transform::fit(FrameKind::Shift, &model, &record)) > 10.0 * ss(&best));
    }
}
