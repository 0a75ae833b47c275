//! Stateless samplers: index → point in the unit cube, so that any shard
//! or resumed run computes the same design for the same index in O(1)
//! memory, however large the sweep.

use crate::rng::Rng;

/// How points are spread over the swept ranges.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Sampler {
    /// Every combination of `points[j]` values per variable (first variable
    /// fastest).
    Grid { points: Vec<u64> },
    /// Latin hypercube: each variable's range in `count` strata, each
    /// stratum used once, strata matched by independent random permutations.
    Lhs { count: u64, seed: u64 },
    /// Owen-scrambled Sobol (sobol_burley), in independently scrambled blocks
    /// of 65 536 points.
    Sobol { count: u64, seed: u64 },
    /// Saltelli's design for Sobol indices (Saltelli 2002, 2010): `base`
    /// rows of a scrambled Sobol sequence in 2d dimensions, A its first d
    /// coordinates and B the others. Each row is the block A, AB_1 … AB_d
    /// (A with column j from B), then BA_1 … BA_d (B with column j from A)
    /// when `second_order`, then B: SALib's order.
    Saltelli {
        base: u64,
        dims: usize,
        seed: u64,
        second_order: bool,
    },
    /// Morris' elementary effects: `trajectories` one-at-a-time paths of
    /// d + 1 points on a grid of `levels` levels per variable, each
    /// variable moved once by Δ = levels / (2 (levels − 1)) in a random
    /// order and direction.
    Morris {
        trajectories: u64,
        dims: usize,
        levels: u64,
        seed: u64,
    },
}

/// Points per Sobol block (sobol_burley's index limit).
pub const SOBOL_BLOCK: u64 = 1 << 16;

impl Sampler {
    /// Number of designs.
    pub fn count(&self) -> u64 {
        match self {
            Sampler::Grid { points } => points.iter().product(),
            Sampler::Lhs { count, .. } | Sampler::Sobol { count, .. } => *count,
            Sampler::Saltelli { base, .. } => base * self.block(),
            Sampler::Morris { trajectories, .. } => trajectories * self.block(),
        }
    }

    /// The sampler's name in sweep files.
    pub fn name(&self) -> &'static str {
        match self {
            Sampler::Grid { .. } => "grid",
            Sampler::Lhs { .. } => "lhs",
            Sampler::Sobol { .. } => "sobol",
            Sampler::Saltelli { .. } => "saltelli",
            Sampler::Morris { .. } => "morris",
        }
    }

    /// Designs per Saltelli base row (d + 2, or 2d + 2 with second order)
    /// or per Morris trajectory (d + 1); 1 for the other samplers.
    pub fn block(&self) -> u64 {
        match self {
            Sampler::Saltelli {
                dims, second_order, ..
            } => {
                let d = *dims as u64;
                if *second_order {
                    2 * d + 2
                } else {
                    d + 2
                }
            }
            Sampler::Morris { dims, .. } => *dims as u64 + 1,
            _ => 1,
        }
    }

    /// The point of design `index`, each coordinate in [0, 1].
    pub fn point(&self, index: u64, dims: usize) -> Vec<f64> {
        match self {
            Sampler::Grid { points } => {
                let mut rest = index;
                points
                    .iter()
                    .map(|&p| {
                        let k = rest % p;
                        rest /= p;
                        if p == 1 {
                            0.5
                        } else {
                            k as f64 / (p - 1) as f64
                        }
                    })
                    .collect()
            }
            Sampler::Lhs { count, seed } => (0..dims)
                .map(|j| {
                    let key = mix(*seed, j as u64);
                    let stratum = permute(index, *count, key);
                    let jitter = Rng::new(mix(key, index)).uniform();
                    (stratum as f64 + jitter) / *count as f64
                })
                .collect(),
            Sampler::Sobol { seed, .. } => {
                let block = index / SOBOL_BLOCK;
                let within = (index % SOBOL_BLOCK) as u32;
                let s = mix(*seed, block) as u32;
                (0..dims)
                    .map(|j| sobol_burley::sample(within, j as u32, s) as f64)
                    .collect()
            }
            Sampler::Saltelli {
                dims,
                seed,
                second_order,
                ..
            } => {
                let d = *dims;
                let (row, k) = (index / self.block(), (index % self.block()) as usize);
                let base = Sampler::Sobol {
                    count: u64::MAX,
                    seed: *seed,
                }
                .point(row, 2 * d);
                let (a, b) = base.split_at(d);
                // k = 0: A; 1..=d: AB_k; then BA_{k-d} (second order); last: B.
                let last = self.block() as usize - 1;
                match k {
                    0 => a.to_vec(),
                    k if k == last => b.to_vec(),
                    k if k <= d => {
                        let mut p = a.to_vec();
                        p[k - 1] = b[k - 1];
                        p
                    }
                    k => {
                        debug_assert!(*second_order);
                        let mut p = b.to_vec();
                        p[k - d - 1] = a[k - d - 1];
                        p
                    }
                }
            }
            Sampler::Morris {
                dims, levels, seed, ..
            } => {
                let d = *dims;
                let (path, step) = (index / self.block(), (index % self.block()) as usize);
                morris_point(d, *levels, mix(*seed, path), step)
            }
        }
    }

    /// Whether the sampler's designs come in blocks that a sensitivity
    /// analysis reads (Saltelli or Morris).
    pub fn is_sensitivity(&self) -> bool {
        matches!(self, Sampler::Saltelli { .. } | Sampler::Morris { .. })
    }
}

/// Point `step` (0 ≤ step ≤ d) of the Morris trajectory drawn from `key`:
/// a start on the grid, then the variables moved one by one, in a random
/// order, each by ±Δ in its own random direction, staying inside [0, 1].
pub fn morris_point(d: usize, levels: u64, key: u64, step: usize) -> Vec<f64> {
    let (start, order, up) = morris_path(d, levels, key);
    let delta = morris_delta(levels);
    let mut p = start;
    for &j in &order[..step] {
        p[j] += if up[j] { delta } else { -delta };
    }
    p
}

/// Δ of a Morris grid with `levels` levels: levels / (2 (levels − 1)), so
/// that every level has a partner Δ away (Morris 1991 with even levels).
pub fn morris_delta(levels: u64) -> f64 {
    levels as f64 / (2.0 * (levels - 1) as f64)
}

/// A trajectory's start, the order its variables move in, and whether
/// each moves up.
pub fn morris_path(d: usize, levels: u64, key: u64) -> (Vec<f64>, Vec<usize>, Vec<bool>) {
    let mut rng = Rng::new(key);
    let delta = morris_delta(levels);
    // Levels i/(levels-1) with a partner Δ above: i < levels/2 (even levels).
    let low = levels / 2;
    let mut start = Vec::with_capacity(d);
    let mut up = Vec::with_capacity(d);
    for _ in 0..d {
        let i = ((rng.uniform() * low as f64) as u64).min(low - 1);
        let x = i as f64 / (levels - 1) as f64;
        let goes_up = rng.uniform() < 0.5;
        start.push(if goes_up { x } else { x + delta });
        up.push(goes_up);
    }
    let mut order: Vec<usize> = (0..d).collect();
    for i in (1..d).rev() {
        let j = ((rng.uniform() * (i + 1) as f64) as usize).min(i);
        order.swap(i, j);
    }
    (start, order, up)
}

/// A 64-bit mix of two words (SplitMix64's finaliser).
pub fn mix(a: u64, b: u64) -> u64 {
    let mut z = a ^ b.wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(17);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A keyed bijection of `[0, n)`: a four-round Feistel network on the
/// smallest even bit width covering n, with cycle walking. Lets a Latin
/// hypercube of any size be drawn one index at a time.
pub fn permute(index: u64, n: u64, key: u64) -> u64 {
    debug_assert!(index < n);
    let bits = (64 - (n.max(2) - 1).leading_zeros()).div_ceil(2) * 2;
    let half = bits / 2;
    let mask = (1u64 << half) - 1;
    let mut x = index;
    loop {
        let (mut l, mut r) = (x >> half, x & mask);
        for round in 0..4u64 {
            let f = mix(key ^ round, r) & mask;
            (l, r) = (r, l ^ f);
        }
        x = (l << half) | r;
        if x < n {
            return x;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permutation_is_a_bijection() {
        for n in [1u64, 2, 3, 10, 97, 1000, 4096] {
            let mut seen = vec![false; n as usize];
            for i in 0..n {
                let p = permute(i, n, 42) as usize;
                assert!(!seen[p], "n={n}: {p} twice");
                seen[p] = true;
            }
        }
    }

    #[test]
    fn lhs_fills_every_stratum_once_per_variable() {
        let s = Sampler::Lhs {
            count: 500,
            seed: 3,
        };
        for j in 0..3 {
            let mut strata: Vec<u64> = (0..500)
                .map(|i| (s.point(i, 3)[j] * 500.0) as u64)
                .collect();
            strata.sort();
            assert_eq!(strata, (0..500).collect::<Vec<_>>());
        }
    }

    #[test]
    fn grid_enumerates_every_combination() {
        let s = Sampler::Grid { points: vec![3, 2] };
        let pts: Vec<Vec<f64>> = (0..s.count()).map(|i| s.point(i, 2)).collect();
        assert_eq!(
            pts,
            vec![
                vec![0.0, 0.0],
                vec![0.5, 0.0],
                vec![1.0, 0.0],
                vec![0.0, 1.0],
                vec![0.5, 1.0],
                vec![1.0, 1.0]
            ]
        );
    }

    #[test]
    fn sobol_points_are_in_the_cube_and_spread() {
        let s = Sampler::Sobol {
            count: 1 << 17,
            seed: 9,
        };
        let mut mean = [0.0; 2];
        for i in (0..1u64 << 17).step_by(97) {
            let p = s.point(i, 2);
            assert!(p.iter().all(|v| (0.0..1.0).contains(v)));
            mean[0] += p[0];
            mean[1] += p[1];
        }
        let n = (1u64 << 17).div_ceil(97) as f64;
        assert!((mean[0] / n - 0.5).abs() < 0.01 && (mean[1] / n - 0.5).abs() < 0.01);
    }
}
