//! Exact hypervolume of a two-objective point set (both minimised) against
//! a reference point: the area dominated by the set and bounded by the
//! reference.

/// The non-dominated subset of `points`, sorted by the first objective.
pub fn front(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut p: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|q| q[0].is_finite() && q[1].is_finite())
        .collect();
    p.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let mut out: Vec<[f64; 2]> = Vec::new();
    for q in p {
        if out.last().is_none_or(|last| q[1] < last[1]) {
            out.push(q);
        }
    }
    out
}

/// Hypervolume of `points` with respect to `reference` (points that do not
/// strictly dominate the reference contribute nothing).
pub fn hypervolume(points: &[[f64; 2]], reference: [f64; 2]) -> f64 {
    let inside: Vec<[f64; 2]> = points
        .iter()
        .copied()
        .filter(|p| p[0] < reference[0] && p[1] < reference[1])
        .collect();
    let f = front(&inside);
    let mut area = 0.0;
    for (i, p) in f.iter().enumerate() {
        let next_x = f.get(i + 1).map_or(reference[0], |q| q[0]);
        area += (next_x - p[0]) * (reference[1] - p[1]);
    }
    area
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_cases() {
        assert_eq!(hypervolume(&[], [1.0, 1.0]), 0.0);
        assert_eq!(hypervolume(&[[0.0, 0.0]], [1.0, 1.0]), 1.0);
        assert_eq!(hypervolume(&[[0.5, 0.5]], [1.0, 2.0]), 0.75);
        // Two points: union of [0,2]×[1,2] ∪ [1,2]×[0,2] in a 2×2 box minus
        // the corner [0,1]×[0,1]: 3.
        assert_eq!(hypervolume(&[[0.0, 1.0], [1.0, 0.0]], [2.0, 2.0]), 3.0);
        // A dominated point and a duplicate add nothing.
        assert_eq!(
            hypervolume(
                &[[0.0, 1.0], [1.0, 0.0], [1.5, 1.5], [1.0, 0.0]],
                [2.0, 2.0]
            ),
            3.0
        );
        // Points outside the reference box add nothing.
        assert_eq!(hypervolume(&[[3.0, 0.0], [0.0, 1.0]], [2.0, 2.0]), 2.0);
        // Three staircase points: 1·3 + 1·2 + 1·1 = 6 in a 3×3 box from 0.
        assert_eq!(
            hypervolume(&[[0.0, 2.0], [1.0, 1.0], [2.0, 0.0]], [3.0, 3.0]),
            6.0
        );
    }
}
