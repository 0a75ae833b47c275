//! The metric registry lists every field of `Metrics` exactly once, in
//! field order, and each entry reads its own field: a metric added to the
//! struct without an entry (or with a getter copied from its neighbour)
//! fails here, and every consumer (CSV, JSON, printout, check, objectives,
//! heatmaps, batch invariance) iterates the registry.

use pamsnake::metrics::{Metrics, Sense, METRICS};

/// `name: value` pairs of the struct's `Debug` text, in field order.
fn fields(m: &Metrics) -> Vec<(String, f64)> {
    let text = format!("{m:?}");
    let body = text
        .strip_prefix("Metrics { ")
        .and_then(|t| t.strip_suffix(" }"))
        .expect("Metrics { … }");
    body.split(", ")
        .map(|kv| {
            let (k, v) = kv.split_once(": ").expect("name: value");
            (k.to_string(), v.parse().expect("a number"))
        })
        .collect()
}

#[test]
fn every_field_has_one_entry_that_reads_it() {
    // Distinct values, so that a getter reading the wrong field shows.
    let m = Metrics {
        mean_vt: 1.0,
        peak_vt: 2.0,
        net_speed: 3.0,
        slip_rms: 4.0,
        work: 5.0,
        cost_of_transport: 6.0,
        max_tension: 7.0,
        max_contraction: 8.0,
        saturated_fraction: 9.0,
        max_joint: 10.0,
        air: 11.0,
        exergy: 12.0,
        exergy_cost_of_transport: 13.0,
        max_pressure: 14.0,
    };
    let fields = fields(&m);
    let names: Vec<&str> = fields.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(
        names,
        pamsnake::metrics::names(),
        "registry vs Metrics fields"
    );
    for (entry, (name, value)) in METRICS.iter().zip(&fields) {
        assert_eq!(
            (entry.get)(&m),
            *value,
            "{name}: getter reads another field"
        );
    }
}

#[test]
fn columns_are_unique_and_name_their_unit() {
    let mut columns: Vec<&str> = METRICS.iter().map(|m| m.column).collect();
    columns.sort();
    columns.dedup();
    assert_eq!(columns.len(), METRICS.len(), "two metrics share a column");
    for m in &METRICS {
        assert!(
            m.column.starts_with(m.name),
            "{}: column {}",
            m.name,
            m.column
        );
        let suffix = match m.unit {
            "mm/s" => "_mm_s",
            "J" => "_j",
            "N" => "_n",
            "NL" => "_nl",
            "kPa" => "_kpa",
            "deg" => "_deg",
            "" => "",
            u => panic!("{}: unit {u} has no column suffix rule", m.name),
        };
        assert_eq!(&m.column[m.name.len()..], suffix, "{}", m.name);
        // From SI: m/s → mm/s, m³ → litres, Pa → kPa, rad → degrees.
        let factor = match m.unit {
            "mm/s" | "NL" => 1000.0,
            "kPa" => 1e-3,
            "deg" => 180.0 / std::f64::consts::PI,
            _ => 1.0,
        };
        assert_eq!(m.factor, factor, "{}: factor", m.name);
        assert!(m.floor > 0.0 && m.tolerance.f64_same_steps <= m.tolerance.f64_other_steps);
    }
}

#[test]
fn file_units_and_objective_senses_follow_the_registry() {
    let m = Metrics {
        mean_vt: 0.012,
        work: 0.5,
        ..Metrics::default()
    };
    assert_eq!(m.in_file_units("mean_vt"), Some(12.0));
    assert_eq!(m.in_file_units("work"), Some(0.5));
    assert_eq!(m.in_file_units("no_such_metric"), None);
    let maximised: Vec<&str> = METRICS
        .iter()
        .filter(|e| e.sense == Sense::Maximize)
        .map(|e| e.name)
        .collect();
    assert_eq!(maximised, ["mean_vt", "peak_vt", "net_speed"]);
}
