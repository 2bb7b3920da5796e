use super::*;

/// Runs one case's quick level and fails with its failing rows.
fn quick(name: &str) -> Report {
    let report = run(Level::Quick, &[name.to_string()]).unwrap();
    assert!(!report.rows.is_empty(), "{name}: no rows");
    let failed: Vec<&Row> = report.rows.iter().filter(|r| !r.pass).collect();
    assert!(failed.is_empty(), "{name}: failed rows {failed:#?}\n{}", report.table());
    report
}

#[test]
fn the_furnace_passes() {
    quick(furnace::NAME);
}

#[test]
fn the_emitting_floor_cube_passes_and_its_exact_system_conserves_power() {
    quick(enclosures::CUBE);
}

#[test]
fn the_howell_squares_pass_with_a_second_order_collocation() {
    for name in [form_factors::PARALLEL, form_factors::PERPENDICULAR] {
        let report = quick(name);
        // The midpoint rule over the receiving square is second order where the kernel is
        // smooth (the opposed squares); the shared edge's log singularity lowers it.
        let order = report.convergence[0].orders.last().copied().unwrap_or(f64::NAN);
        let least = if name == form_factors::PARALLEL { 1.8 } else { 0.8 };
        assert!(order > least, "{name}: observed order {order}");
    }
}

#[test]
fn the_square_emitter_passes() {
    quick(form_factors::EMITTER);
}

#[test]
fn the_point_light_cube_passes() {
    quick(enclosures::POINT);
}

#[test]
fn the_contact_room_passes() {
    quick(enclosures::CONTACT);
}

#[test]
fn an_unknown_case_is_refused_with_the_list() {
    let err = run(Level::Quick, &["nope".to_string()]).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("`nope`") && msg.contains(furnace::NAME), "{msg}");
}

#[test]
fn a_failing_row_shows_in_the_table_and_the_json() {
    let report = Report {
        level: Level::Quick,
        rows: vec![
            Row::new("x", "v", "q", 2.0, 2.1, 0.01),
            Row::new("x", "v", "zero", 0.0, 0.002, 0.001),
        ],
        convergence: vec![Convergence::new("x", "v", "q", vec![0.2, 0.1], vec![0.04, 0.01])],
        seconds: 1.0,
    };
    // 0.1 / 2 = 5 % relative; the zero-expected row's error is absolute.
    assert!((report.rows[0].error - 0.05).abs() < 1e-12 && !report.rows[0].pass);
    assert!((report.rows[1].error - 0.002).abs() < 1e-12 && !report.rows[1].pass);
    // Errors 4× smaller at half the size: order 2.
    assert!((report.convergence[0].orders[0] - 2.0).abs() < 1e-12);
    assert!(!report.passed() && report.failures() == 2);
    let table = report.table();
    assert!(table.contains("FAIL") && table.contains("2 rows, 2 failed"), "{table}");
    let json: serde_json::Value = serde_json::from_str(&report.to_json()).unwrap();
    assert_eq!(json["rows"][0]["pass"], false);
    assert_eq!(json["level"], "quick");
}

#[test]
fn the_cubes_exact_system_radiates_phi_over_one_minus_rho() {
    // Independent of the solver: the 6×6 solution's Σ B·A (b + t + 4s, unit faces) must be
    // Φ/(1 − ρ) for Φ = 1 W, since its factors close each face's hemisphere.
    for rho in [0.3, 0.5, 0.9] {
        let [b, t, s] = enclosures::cube_exact_for_tests(rho);
        let total = b + t + 4.0 * s;
        assert!((total - 1.0 / (1.0 - rho)).abs() < 1e-12, "ρ = {rho}: {total}");
    }
}
