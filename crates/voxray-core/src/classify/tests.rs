use super::*;

fn tf() -> TransferFunction {
    TransferFunction::new(
        vec![(0.0, [0.0, 0.0, 0.0]), (100.0, [1.0, 0.5, 0.0])],
        vec![(10.0, 0.0), (20.0, 0.5), (30.0, 0.0)],
    )
    .unwrap()
}

#[test]
fn piecewise_linear_with_constant_ends() {
    let t = tf();
    assert_eq!(t.opacity(-5.0), 0.0);
    assert_eq!(t.opacity(15.0), 0.25);
    assert_eq!(t.opacity(20.0), 0.5);
    assert_eq!(t.opacity(1e9), 0.0);
    assert_eq!(t.color(50.0), [0.5, 0.25, 0.0]);
    assert_eq!(t.color(500.0), [1.0, 0.5, 0.0]);
}

#[test]
fn out_of_order_points_are_rejected() {
    let e = TransferFunction::new(vec![(0.0, [0.0; 3])], vec![(5.0, 0.1), (1.0, 0.2)]).unwrap_err();
    assert!(e.to_string().contains("increasing order"), "{e}");
    assert!(TransferFunction::new(vec![(0.0, [1.5, 0.0, 0.0])], vec![(0.0, 0.1)]).is_err());
    assert!(TransferFunction::new(vec![(f32::NAN, [0.0; 3])], vec![(0.0, 0.1)]).is_err());
    assert!(TransferFunction::new(vec![], vec![(0.0, 0.1)]).is_err());
}

#[test]
fn step_edges_are_allowed() {
    // Two points at the same value make a step.
    let t = TransferFunction::new(vec![(0.0, [1.0; 3])], vec![(5.0, 0.0), (5.0, 1.0)]).unwrap();
    assert_eq!(t.opacity(4.999), 0.0);
    assert_eq!(t.opacity(5.0), 1.0);
}

#[test]
fn kappa_matches_opacity_per_unit_distance() {
    let c = Classifier::new(vec![tf()], 2.0).unwrap();
    let k = c.optical(20.0, 0.0).kappa;
    // Over one unit distance the opacity is the TF's opacity.
    assert!(((1.0 - (-k * 2.0).exp()) - 0.5).abs() < 1e-6);
}

#[test]
fn combined_tfs_add_extinction_and_weight_colour() {
    let red = TransferFunction::new(vec![(0.0, [1.0, 0.0, 0.0])], vec![(0.0, 0.5)]).unwrap();
    let blue = TransferFunction::new(vec![(0.0, [0.0, 0.0, 1.0])], vec![(0.0, 0.75)]).unwrap();
    let c = Classifier::new(vec![red, blue], 1.0).unwrap();
    let o = c.optical(0.0, 0.0);
    // 1 - (1 - 0.5)(1 - 0.75) = 0.875
    assert!(((1.0 - (-o.kappa).exp()) - 0.875).abs() < 1e-6);
    let (kr, kb) = (2f32.ln(), 4f32.ln());
    assert!((o.color[0] - kr / (kr + kb)).abs() < 1e-6);
    assert!((o.color[2] - kb / (kr + kb)).abs() < 1e-6);
}

#[test]
fn transparency_of_ranges() {
    let c = Classifier::new(vec![tf()], 1.0).unwrap();
    assert!(c.is_transparent(-100.0, 10.0));
    assert!(!c.is_transparent(-100.0, 11.0));
    assert!(!c.is_transparent(12.0, 13.0));
    assert!(!c.is_transparent(0.0, 1000.0)); // the peak at 20 lies inside
    assert!(c.is_transparent(30.0, 1000.0));
}

#[test]
fn tf2d_bilinear_lookup() {
    // 2 values × 2 gradient magnitudes; opacity only at high gradient and high value.
    let table = vec![[0.0; 4], [0.0; 4], [0.0; 4], [1.0, 1.0, 1.0, 1.0]];
    let t = TransferFunction2D::new(table, 2, 2, (0.0, 10.0), (0.0, 1.0)).unwrap();
    assert_eq!(t.lookup(10.0, 1.0)[3], 1.0);
    assert_eq!(t.lookup(5.0, 0.5)[3], 0.25);
    assert_eq!(t.lookup(10.0, 0.0)[3], 0.0);
    assert!(!t.is_transparent(0.0, 4.0)); // bilinear support reaches v=10's column
    assert!(TransferFunction2D::new(vec![[0.0; 4]; 3], 2, 2, (0.0, 1.0), (0.0, 1.0)).is_err());
}
