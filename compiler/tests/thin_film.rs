//! Thin film: spectral tables, the exact Airy reference, the talk's LUT and its measured
//! error (DESIGN.md "Accuracy and speed", thin film reference sanity checks).

use lacquer_compiler::thin_film::*;

fn wavelengths() -> impl Iterator<Item = f32> {
    (0..N_SAMPLES).map(wavelength_nm)
}

/// Independent unpolarised Fresnel reflectance of a real interface (n_i -> n_t), for checks.
fn fresnel_exact(cos_i: f64, n_i: f64, n_t: f64) -> f64 {
    let sin_t2 = (n_i / n_t).powi(2) * (1.0 - cos_i * cos_i);
    if sin_t2 >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t2).sqrt();
    let rs = (n_i * cos_i - n_t * cos_t) / (n_i * cos_i + n_t * cos_t);
    let rp = (n_t * cos_i - n_i * cos_t) / (n_t * cos_i + n_i * cos_t);
    0.5 * (rs * rs + rp * rp)
}

fn argmax(t: &[f32; N_SAMPLES]) -> (f32, f32) {
    let (i, v) = t.iter().enumerate().fold((0, f32::MIN), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
    (wavelength_nm(i), v)
}

#[test]
fn tables_match_published_values() {
    assert_eq!(wavelength_nm(0), 360.0);
    assert_eq!(wavelength_nm(N_SAMPLES - 1), 830.0);
    // Peaks of the CIE 1931 2° CMFs on the 5 nm grid (CIE 015).
    let (lx, x) = argmax(&CIE_X);
    let (ly, y) = argmax(&CIE_Y);
    let (lz, z) = argmax(&CIE_Z);
    assert!((595.0..=600.0).contains(&lx) && (x - 1.0622).abs() < 1e-6, "x̄ peak {x} at {lx}");
    assert!(ly == 555.0 && y == 1.0, "ȳ peak {y} at {ly}");
    assert!((445.0..=450.0).contains(&lz) && (z - 1.7826).abs() < 1e-6, "z̄ peak {z} at {lz}");
    // A few spot values of CIE 015 (5 nm table) and D65 (ISO 11664-2).
    let at = |t: &[f32; N_SAMPLES], nm: f32| t[((nm - 360.0) / 5.0) as usize];
    assert_eq!(at(&CIE_Y, 360.0), 0.000003917);
    assert_eq!(at(&CIE_X, 700.0), 0.01135916);
    assert_eq!(at(&CIE_Z, 500.0), 0.27200);
    assert_eq!(at(&D65_SPD, 560.0), 100.0);
    assert_eq!(at(&D65_SPD, 460.0), 117.812);
    assert_eq!(at(&D65_SPD, 830.0), 60.3125);
    // Sums over the 5 nm table (computed in f64 from the source tables).
    let sum = |f: &dyn Fn(usize) -> f64| (0..N_SAMPLES).map(f).sum::<f64>();
    let sy = sum(&|i| CIE_Y[i] as f64);
    assert!((sy - 21.371408).abs() < 1e-4, "Σȳ = {sy}");
    let sx = sum(&|i| CIE_X[i] as f64);
    let sz = sum(&|i| CIE_Z[i] as f64);
    // The three CMFs have equal area (equal-energy white at x = y = 1/3), to 0.04 %.
    assert!((sx / sy - 1.0).abs() < 4e-4 && (sz / sy - 1.0).abs() < 4e-4, "{sx} {sy} {sz}");
    let syd = sum(&|i| CIE_Y[i] as f64 * D65_SPD[i] as f64);
    assert!((syd - 2113.4594).abs() < 1e-2, "Σȳ·D65 = {syd}"); // × 5 nm = 10567.3 (CIE 015)
    let sxd = sum(&|i| CIE_X[i] as f64 * D65_SPD[i] as f64);
    let szd = sum(&|i| CIE_Z[i] as f64 * D65_SPD[i] as f64);
    // D65's tristimulus values (CIE 015: 95.047, 100, 108.883 at 1 nm; 108.897 at 5 nm).
    assert!((100.0 * sxd / syd - 95.047).abs() < 0.01, "X = {}", 100.0 * sxd / syd);
    assert!((100.0 * szd / syd - 108.897).abs() < 0.01, "Z = {}", 100.0 * szd / syd);
}

#[test]
fn d65_chromaticity() {
    let [x, y, z] = spectral_to_xyz(|_| 1.0);
    assert!((y - 1.0).abs() < 1e-6);
    let (cx, cy) = (x / (x + y + z), y / (x + y + z));
    assert!((cx - 0.3127).abs() < 1e-3 && (cy - 0.3290).abs() < 1e-3, "D65 at ({cx}, {cy})");
    // Tighter: the 5 nm tables land at (0.31271, 0.32901).
    assert!((cx - 0.3127).abs() < 2e-4 && (cy - 0.3290).abs() < 2e-4, "D65 at ({cx}, {cy})");
}

#[test]
fn matrix_maps_d65_white_to_rgb_white() {
    let w = [0.95047f64, 1.0, 1.08883];
    for row in XYZ_TO_LINEAR_REC709 {
        let v: f64 = (0..3).map(|j| row[j] * w[j]).sum();
        assert!((v - 1.0).abs() < 1e-4, "{v}");
    }
}

#[test]
fn reflectance_one_gives_white() {
    assert_eq!(spectral_to_linear_rec709(|_| 1.0), [1.0, 1.0, 1.0]);
    for s in [1, 2, 7, 16] {
        let w = spectral_to_linear_rec709_substeps(|_| 1.0, s);
        assert!(w.iter().all(|&c| (c - 1.0).abs() < 1e-6), "substeps {s}: {w:?}");
    }
    // Linear: a constant reflectance r gives grey r.
    let g = spectral_to_linear_rec709(|_| 0.25);
    assert!(g.iter().all(|&c| (c - 0.25).abs() < 1e-6), "{g:?}");
    // A film on a perfect mirror-like substrate with no absorption is... not white; but a
    // film index-matched to air on a substrate index-matched too reflects nothing.
    assert_eq!(reference_rgb(300.0, 0.7, 1.0, [0.0; 3]), [0.0; 3]);
    // Monochromatic check: a red-only spectrum is reddish.
    let red = spectral_to_linear_rec709(|l| if l > 600.0 { 1.0 } else { 0.0 });
    assert!(red[0] > 3.0 * red[1] && red[0] > 3.0 * red[2], "{red:?}");
}

#[test]
fn thickness_zero_is_the_bare_interface() {
    let cases = [
        (1.0, 1.3, 1.5),
        (1.0, 1.5, 1.5),
        (1.0, 1.3, 1.2),
        (1.0, 2.0, 38.0),
        (1.5, 1.0, 1.5),
        (1.5, 1.3, 1.0),
        (1.0, 1.3, 1.0),
    ];
    for (n0, n1, n2) in cases {
        for k in 0..=20 {
            let cos = k as f32 / 20.0;
            let want = fresnel_exact(cos as f64, n0 as f64, n2 as f64) as f32;
            for l in wavelengths() {
                let r = airy_reflectance(l, 0.0, cos, n0, n1, n2);
                assert!((r - want).abs() < 1e-5, "n {n0} {n1} {n2} cos {cos} λ {l}: {r} vs {want}");
            }
        }
    }
    // ... and so the reference at d = 0 is the bare substrate's Fresnel (grey).
    let n2 = ior_from_f0(0.04);
    for cos in [0.1f32, 0.5, 1.0] {
        let want = fresnel_exact(cos as f64, 1.0, n2 as f64) as f32;
        let rgb = reference_rgb(0.0, cos, 1.3, [0.04; 3]);
        assert!(rgb.iter().all(|&c| (c - want).abs() < 1e-5), "{rgb:?} vs {want}");
    }
}

#[test]
fn airy_known_cases() {
    // Quarter-wave anti-reflection coating: n1 = √n2, d = λ / (4 n1) at normal incidence.
    let n2 = 1.5f32;
    let n1 = n2.sqrt();
    let r = airy_reflectance(550.0, 550.0 / (4.0 * n1), 1.0, 1.0, n1, n2);
    assert!(r < 1e-6, "quarter-wave AR: {r}");
    // Half-wave film is absent at its design wavelength.
    let r = airy_reflectance(550.0, 550.0 / (2.0 * 1.3), 1.0, 1.0, 1.3, 1.5);
    assert!((r - 0.04).abs() < 1e-6, "half-wave: {r}");
    // Normal incidence, quarter wave, high-index film: ((1 - n1²/n2)/(1 + n1²/n2))².
    let (n1, n2) = (2.0f64, 1.5f64);
    let want = ((1.0 - n1 * n1 / n2) / (1.0 + n1 * n1 / n2)).powi(2) as f32;
    let r = airy_reflectance(500.0, (500.0 / (4.0 * n1)) as f32, 1.0, 1.0, n1 as f32, n2 as f32);
    assert!((r - want).abs() < 1e-5, "{r} vs {want}");
    // Frustrated TIR: glass | air gap | glass past the critical angle (cos 0.5: n0 sin θ =
    // 1.30 > 1). No gap: no interface; thick gap: total reflection; monotonic in between.
    let mut last = -1.0;
    for d in [0.0f32, 10.0, 30.0, 100.0, 300.0, 1000.0, 3000.0] {
        let r = airy_reflectance(550.0, d, 0.5, 1.5, 1.0, 1.5);
        assert!(r >= last - 1e-6, "FTIR not monotonic at {d}: {r} < {last}");
        last = r;
        if d == 0.0 {
            assert!(r < 1e-6, "{r}");
        }
    }
    assert!(last > 1.0 - 1e-6, "thick gap: {last}");
    // TIR at the substrate only (n0 1.6, film 1.7 propagates, substrate 1.0 does not):
    // lossless, nothing transmitted, R = 1 whatever the thickness.
    for d in [0.0f32, 50.0, 333.0, 5000.0] {
        let r = airy_reflectance(600.0, d, 0.5, 1.6, 1.7, 1.0);
        assert!((r - 1.0).abs() < 1e-5, "TIR at substrate, d {d}: {r}");
    }
    // Grazing incidence reflects everything.
    assert_eq!(airy_reflectance(500.0, 250.0, 0.0, 1.0, 1.3, 1.5), 1.0);
}

#[test]
fn energy_is_conserved_everywhere() {
    let iors = [1.0f32, 1.3, 1.5, 2.5, 38.0];
    let mut n = 0;
    for &n0 in &[1.0f32, 1.5] {
        for &n1 in &iors {
            for &n2 in &iors {
                for k in 0..=16 {
                    let cos = (k as f32 / 16.0).powi(2);
                    for d in [0.0f32, 1.0, 37.0, 100.0, 250.0, 400.0, 777.0, 2000.0, 20000.0, 1e6] {
                        for l in wavelengths().step_by(3) {
                            let r = airy_reflectance(l, d, cos, n0, n1, n2);
                            assert!(
                                r.is_finite() && (0.0..=1.0).contains(&r),
                                "R {r}: λ {l} d {d} cos {cos} n {n0} {n1} {n2}"
                            );
                            n += 1;
                        }
                    }
                }
            }
        }
    }
    assert!(n > 100_000);
    // Degenerate inputs stay in range too.
    for r in [
        airy_reflectance(500.0, -10.0, 0.5, 1.0, 1.3, 1.5),
        airy_reflectance(500.0, 100.0, 1.5, 1.0, 1.3, 1.5),
        airy_reflectance(500.0, 100.0, -0.2, 1.0, 1.3, 1.5),
        airy_reflectance(500.0, 100.0, 0.5, 1.0, 1.0, 1.0),
    ] {
        assert!(r.is_finite() && (0.0..=1.0).contains(&r), "{r}");
    }
}

#[test]
fn large_thickness_goes_grey() {
    // Incoherent limit: R = (R01 + R12 - 2 R01 R12) / (1 - R01 R12) (per polarisation).
    for (cos, f0) in [(1.0f32, 0.04f32), (0.5, 0.04), (1.0, 0.5), (0.3, 0.9)] {
        let rgb = reference_rgb(20000.0, cos, 1.3, [f0; 3]);
        let mean = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
        let spread = rgb.iter().map(|c| (c - mean).abs()).fold(0.0, f32::max);
        assert!(spread < 0.03 * mean, "cos {cos} F0 {f0}: not grey {rgb:?}");
        // Compare with the incoherent sum at normal incidence.
        if cos == 1.0 {
            let n2 = ior_from_f0(f0) as f64;
            let (r01, r12) = (fresnel_exact(1.0, 1.0, 1.3), fresnel_exact(1.0, 1.3, n2));
            let inc = ((r01 + r12 - 2.0 * r01 * r12) / (1.0 - r01 * r12)) as f32;
            assert!((mean - inc).abs() < 0.03 * inc, "F0 {f0}: {mean} vs incoherent {inc}");
        }
    }
    // ... while a thin film is coloured.
    let rgb = reference_rgb(300.0, 1.0, 1.3, [0.04; 3]);
    let mean = (rgb[0] + rgb[1] + rgb[2]) / 3.0;
    assert!(rgb.iter().any(|c| (c - mean).abs() > 0.1 * mean), "300 nm should be coloured: {rgb:?}");
}

#[test]
fn correlation_factor_follows_the_talk() {
    // For r1 = 0.04 (film 1.5) P(r1, k) peaks at k ≈ 0.5 ...
    let ks: Vec<f32> = (1..1000).map(|i| i as f32 / 1000.0).collect();
    let best = ks.iter().copied().fold(0.0f32, |b, k| {
        if peak_deviation(TALK_FILM_IOR, k) > peak_deviation(TALK_FILM_IOR, b) {
            k
        } else {
            b
        }
    });
    assert!((best - CORRELATION_K).abs() < 0.02, "argmax k = {best}");
    // ... and P̄ = P(r1, r2) / P(r1, k) is close to 4 r2 (1 - r2) ("roughly parabolic"):
    // within 0.01 from r2 = 0.2 up; below, where r2 nears r1 and the film vanishes
    // (P = 0 at r2 = 0.04), the parabola overestimates (0.31 against 0.36 at 0.1).
    let pk = peak_deviation(TALK_FILM_IOR, CORRELATION_K);
    for r2 in [0.1f32, 0.2, 0.35, 0.5, 0.65, 0.8, 0.95] {
        let pbar = peak_deviation(TALK_FILM_IOR, r2) / pk;
        let tol = if r2 < 0.2 { 0.06 } else { 0.01 };
        assert!((pbar - 4.0 * r2 * (1.0 - r2)).abs() < tol, "r2 {r2}: P̄ {pbar}");
    }
    assert!(peak_deviation(TALK_FILM_IOR, 0.04) < 1e-6, "film = substrate: no film");
}

#[test]
fn lut_is_in_range_and_deterministic() {
    let a = build_lut(64, 16, KHR_DEFAULT_FILM_IOR);
    let b = build_lut(64, 16, KHR_DEFAULT_FILM_IOR);
    assert_eq!(a, b);
    assert_eq!(a.rgba.len(), 64 * 16);
    assert_eq!((a.thickness_min_nm, a.thickness_max_nm), (0.0, THICKNESS_MAX_NM));
    let (mut lo, mut hi) = (f32::MAX, f32::MIN);
    for t in &a.rgba {
        assert_eq!(t[3], 1.0);
        for &c in &t[..3] {
            assert!(c.is_finite() && (0.0..=1.0).contains(&c));
            lo = lo.min(c);
            hi = hi.max(c);
        }
    }
    // The clamp does not bite: the offset stays well inside (-0.5, 0.5).
    assert!(lo > 0.05 && hi < 0.95, "LUT range [{lo}, {hi}]");
    eprintln!("LUT (film 1.3) stored range [{lo:.4}, {hi:.4}] (offset + 0.5)");
    // At thickness ~0 the offset is exact Fresnel - Schlick of the k = 0.5 substrate: tiny.
    let s = a.sample(0.0, 1.0);
    assert!(s.iter().all(|&c| (c - 0.5).abs() < 0.02), "{s:?}");
    // Sampling at a texel centre returns the texel.
    let t = a.rgba[5 * 64 + 17];
    let s = a.sample((17.5 / 64.0) * THICKNESS_MAX_NM, 5.5 / 16.0);
    for c in 0..3 {
        assert!((s[c] - t[c]).abs() < 1e-5);
    }
    // The talk's own film builds in range too.
    let c = build_lut(32, 8, TALK_FILM_IOR);
    assert!(c.rgba.iter().all(|t| t.iter().all(|&v| (0.0..=1.0).contains(&v))));
}

#[test]
fn approx_with_intensity_zero_is_plain_fresnel() {
    let lut = build_lut(16, 4, KHR_DEFAULT_FILM_IOR);
    let f = [0.3, 0.5, 0.9];
    assert_eq!(approx_rgb(&lut, 300.0, 0.7, 0.0, [0.04; 3], f), f);
    // F0 = 0 or 1: P̄ = 0, no film.
    assert_eq!(approx_rgb(&lut, 300.0, 0.7, 1.0, [0.0, 1.0, 0.0], f), f);
}

/// Measured: the talk's LUT approximation against the exact spectral reference.
#[test]
fn measure_lut_approximation_error() {
    struct Stats {
        sum2: f64,
        max: f32,
        n: usize,
        at: (f32, f32),
    }
    let cases: [(&str, [f32; 3]); 2] = [("dielectric F0 0.04", [0.04; 3]), ("metal-like F0 (0.9, 0.6, 0.2)", [0.9, 0.6, 0.2])];
    for film in [KHR_DEFAULT_FILM_IOR, TALK_FILM_IOR] {
        let lut = build_lut(DEFAULT_LUT_WIDTH, DEFAULT_LUT_HEIGHT, film);
        for (name, f0) in cases {
            let mut approx = Stats { sum2: 0.0, max: 0.0, n: 0, at: (0.0, 0.0) };
            let mut plain = Stats { sum2: 0.0, max: 0.0, n: 0, at: (0.0, 0.0) };
            for ti in 0..=36 {
                let d = 100.0 + 25.0 * ti as f32;
                for ci in 0..=18 {
                    let cos = 0.1 + 0.05 * ci as f32;
                    let reference = reference_rgb(d, cos, film, f0);
                    let fresnel = f0.map(|f| schlick(f, cos));
                    let a = approx_rgb(&lut, d, cos, 1.0, f0, fresnel);
                    for c in 0..3 {
                        for (s, v) in [(&mut approx, a[c]), (&mut plain, fresnel[c])] {
                            let e = (v - reference[c]).abs();
                            s.sum2 += (e as f64).powi(2);
                            s.n += 1;
                            if e > s.max {
                                s.max = e;
                                s.at = (d, cos);
                            }
                        }
                    }
                }
            }
            let rms = |s: &Stats| (s.sum2 / s.n as f64).sqrt() as f32;
            eprintln!(
                "thin film {film} on {name}, d 100..1000 nm, cos 0.1..1, intensity 1: LUT approx RMS {:.4} max {:.4} (at d {} cos {:.2}); no film (Schlick only) RMS {:.4} max {:.4}",
                rms(&approx), approx.max, approx.at.0, approx.at.1, rms(&plain), plain.max
            );
            // Loose bounds: the talk calls it "very rough, but physically motivated".
            // It is a bounded perturbation: the interference swings themselves reach ~0.35
            // here (the "no film" max), so the approximation must stay well within that.
            assert!(rms(&approx) < 0.1 && approx.max < 0.35, "{name}: error out of bounds");
            // Where the film is visible (film IOR differs from every substrate IOR; not so
            // for film 1.5 on F0 0.04, whose IOR is 1.5 too, and where the reference shows no
            // film at all while the approximation still adds 4 F0 (1 - F0) = 0.15 of the
            // LUT's offset), it must beat ignoring the film.
            let film_visible = f0.iter().all(|&f| (ior_from_f0(f) - film).abs() > 0.05);
            if film_visible {
                assert!(rms(&approx) < rms(&plain), "{name}: approximation worse than no film");
            }
        }
    }
}

/// At F0 = k = 0.5 the approximation is the LUT itself (P̄ = 1, the Schlick terms cancel),
/// so its error against the reference is the LUT's sampling error alone.
#[test]
fn lut_sampling_error_at_the_correlation_point() {
    let lut = build_lut(DEFAULT_LUT_WIDTH, DEFAULT_LUT_HEIGHT, KHR_DEFAULT_FILM_IOR);
    let f0 = [CORRELATION_K; 3];
    let (mut max, mut sum2, mut n) = (0.0f32, 0.0f64, 0);
    for ti in 0..=45 {
        let d = 10.0 + 43.0 * ti as f32; // off the texel centres
        for ci in 0..=20 {
            let cos = 0.02 + 0.049 * ci as f32;
            let reference = reference_rgb(d, cos, KHR_DEFAULT_FILM_IOR, f0);
            let a = approx_rgb(&lut, d, cos, 1.0, f0, f0.map(|f| schlick(f, cos)));
            for c in 0..3 {
                let e = (a[c] - reference[c]).abs();
                max = max.max(e);
                sum2 += (e as f64).powi(2);
                n += 1;
            }
        }
    }
    let rms = (sum2 / n as f64).sqrt();
    eprintln!("LUT {DEFAULT_LUT_WIDTH}x{DEFAULT_LUT_HEIGHT} sampling error at F0 = k: RMS {rms:.5} max {max:.5}");
    // Worst near grazing, where Schlick bends fastest across a 1/64 texel in cos θ.
    assert!(max < 0.02 && rms < 0.002, "bilinear LUT error RMS {rms} max {max}");
}
