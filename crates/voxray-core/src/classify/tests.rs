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

/// The pre-classification table gives a classifier's opacity and colour to within the chord
/// error of its entries (two transfer functions combined, as the bone + skin preset), and a
/// range it calls transparent looks up α = 0 at every value in it.
#[test]
fn the_pre_classification_table_follows_the_classifier() {
    let skin = TransferFunction::new(
        vec![(-1024.0, [0.0; 3]), (-500.0, [0.93, 0.72, 0.6]), (0.0, [0.96, 0.8, 0.7])],
        vec![(-1024.0, 0.0), (-650.0, 0.0), (-400.0, 0.06), (-200.0, 0.0)],
    )
    .unwrap();
    let bone = TransferFunction::new(
        vec![(150.0, [0.55, 0.25, 0.15]), (1200.0, [1.0, 0.98, 0.92])],
        vec![(150.0, 0.0), (350.0, 0.35), (800.0, 0.75), (3071.0, 0.9)],
    )
    .unwrap();
    let cls = Classifier::new(vec![skin, bone], 1.0).unwrap();
    let (lo, hi) = (-1024.0f32, 3071.0f32);
    let t = PreTable::new(&cls, lo, hi).unwrap();
    let mut seed = 9u32;
    let mut worst = 0.0f32;
    for _ in 0..20000 {
        let v = lo + crate::testutil::lcg(&mut seed) * (hi - lo);
        let (a, c) = cls.alpha_color(v, 0.0);
        let (ta, tc) = t.alpha_color(v);
        worst = worst.max((a - ta).abs());
        if a > 0.01 {
            for k in 0..3 {
                assert!((c[k] - tc[k]).abs() < 2e-3, "{v}: colour {c:?} vs {tc:?}");
            }
        }
    }
    assert!(worst < 1e-3, "opacity off by {worst}");
    for _ in 0..2000 {
        let a = lo + crate::testutil::lcg(&mut seed) * (hi - lo);
        let b = a + crate::testutil::lcg(&mut seed) * 300.0;
        if t.is_transparent(a, b) {
            for i in 0..=64 {
                let v = a + (b - a) * i as f32 / 64.0;
                assert_eq!(t.alpha_color(v).0, 0.0, "{v} in {a}..{b}");
            }
        }
    }
    // air and fat are transparent; the skin band is not
    assert!(t.is_transparent(-1024.0, -700.0) && !t.is_transparent(-500.0, -450.0));
    assert!(PreTable::new(&cls, 0.0, f32::NAN).is_none());
}

/// The table's majorant over a value range bounds every look-up in it and is attained by one
/// of the entries those look-ups lerp between (brute force over random ranges).
#[test]
fn the_tables_majorant_bounds_every_look_up_in_its_range() {
    let tf = TransferFunction::new(
        vec![(0.0, [1.0; 3])],
        vec![(0.0, 0.0), (20.0, 0.7), (21.0, 0.0), (60.0, 0.2), (90.0, 0.9), (91.0, 0.1)],
    )
    .unwrap();
    let cls = Classifier::new(vec![tf], 1.0).unwrap();
    let t = OpticalTable::new(&cls, -5.0, 100.0, 0.5).unwrap();
    let mut seed = 3u32;
    for _ in 0..300 {
        let a = -10.0 + 115.0 * crate::testutil::lcg(&mut seed);
        let b = a + 40.0 * crate::testutil::lcg(&mut seed).powi(3);
        let m = t.max_kappa(a, b);
        let mut seen = 0.0f32;
        for i in 0..=400 {
            let v = a + (b - a) * i as f32 / 400.0;
            let k = t.optical(v).kappa;
            assert!(k <= m, "{a}…{b}: κ({v}) = {k} above {m}");
            seen = seen.max(k);
        }
        // (and it is the largest entry those look-ups lerp between: each entry is the
        // look-up at its own value)
        let (lo, h) = (-5.0f32, 105.0f32 / 4095.0);
        let x = |v: f32| ((v - lo) / h).clamp(0.0, 4095.0);
        let (i0, i1) = (x(a).floor() as usize, (x(b).ceil() as usize).min(4095));
        let want = (i0..=i1).map(|i| t.optical(lo + i as f32 * h).kappa).fold(0.0f32, f32::max);
        assert!((m - want).abs() <= 1e-5 * want.max(1.0) && m >= seen, "{a}…{b}: {m} vs {want}");
    }
}
