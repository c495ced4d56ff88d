//! Statistical tests of every BSDF: chi-square of `sample` against `pdf`, sample weights
//! against eval/pdf, energy conservation (white furnace), reciprocity.

use super::*;
use crate::sampling::chi2::chi2_sphere;
use crate::sampling::Pcg32;
use glam::{Vec2, Vec3};

fn all_materials() -> Vec<(&'static str, Material)> {
    let mk = |name: &'static str, kind: MaterialKind| {
        (
            name,
            Material {
                name: name.into(),
                kind,
                two_sided: false,
                normal_map: None,
                alpha: None,
            },
        )
    };
    let c = |v: f32| Texture::constant(v);
    let (al_eta, al_k) = ior::conductor("Al").unwrap();
    vec![
        mk(
            "diffuse",
            MaterialKind::Diffuse {
                reflectance: Texture::Constant(Vec3::new(0.8, 0.5, 0.2)),
            },
        ),
        mk(
            "roughdiffuse",
            MaterialKind::RoughDiffuse {
                reflectance: Texture::Constant(Vec3::new(0.8, 0.5, 0.2)),
                alpha: c(0.5),
                fast: false,
            },
        ),
        mk(
            "roughdiffuse-fast",
            MaterialKind::RoughDiffuse {
                reflectance: Texture::Constant(Vec3::new(0.8, 0.5, 0.2)),
                alpha: c(0.9),
                fast: true,
            },
        ),
        mk(
            "blend",
            MaterialKind::Blend {
                first: Box::new(Material::diffuse(Vec3::new(0.2, 0.4, 0.8))),
                second: Box::new(Material {
                    name: "cu".into(),
                    kind: MaterialKind::RoughConductor {
                        distribution: MicrofacetType::Ggx,
                        alpha_u: c(0.15),
                        alpha_v: c(0.15),
                        eta: al_eta,
                        k: al_k,
                        specular: c(1.0),
                    },
                    two_sided: false,
                    normal_map: None,
                    alpha: None,
                }),
                weight: c(0.3),
            },
        ),
        mk(
            "blend-glass",
            MaterialKind::Blend {
                first: Box::new(Material {
                    name: "glass".into(),
                    kind: MaterialKind::Dielectric {
                        eta: 1.5,
                        reflect: c(1.0),
                        transmit: c(1.0),
                    },
                    two_sided: false,
                    normal_map: None,
                    alpha: None,
                }),
                second: Box::new(Material::diffuse(Vec3::new(0.8, 0.5, 0.2))),
                weight: c(0.3),
            },
        ),
        mk(
            "roughconductor-ggx",
            MaterialKind::RoughConductor {
                distribution: MicrofacetType::Ggx,
                alpha_u: c(0.2),
                alpha_v: c(0.2),
                eta: al_eta,
                k: al_k,
                specular: c(1.0),
            },
        ),
        mk(
            "roughconductor-aniso",
            MaterialKind::RoughConductor {
                distribution: MicrofacetType::Ggx,
                alpha_u: c(0.1),
                alpha_v: c(0.4),
                eta: al_eta,
                k: al_k,
                specular: c(1.0),
            },
        ),
        mk(
            "roughconductor-beckmann",
            MaterialKind::RoughConductor {
                distribution: MicrofacetType::Beckmann,
                alpha_u: c(0.3),
                alpha_v: c(0.3),
                eta: al_eta,
                k: al_k,
                specular: c(1.0),
            },
        ),
        mk(
            "plastic",
            MaterialKind::Plastic {
                eta: 1.5,
                diffuse: Texture::Constant(Vec3::new(0.5, 0.3, 0.9)),
                specular: c(1.0),
                nonlinear: false,
            },
        ),
        mk(
            "roughplastic",
            Material::rough_plastic(
                MicrofacetType::Ggx,
                0.15,
                1.5,
                Texture::Constant(Vec3::new(0.885809, 0.698859, 0.666422)),
                c(1.0),
                false,
            ),
        ),
        mk(
            "roughplastic-beckmann-nonlinear",
            Material::rough_plastic(
                MicrofacetType::Beckmann,
                0.4,
                1.5,
                Texture::Constant(Vec3::new(0.6, 0.6, 0.6)),
                c(1.0),
                true,
            ),
        ),
        mk(
            "metallicroughness",
            Material::metallic_roughness(
                Texture::Constant(Vec3::new(0.9, 0.6, 0.3)),
                c(0.4),
                c(0.25),
                0.3,
            ),
        ),
        mk(
            "metallicroughness-shiny-metal",
            Material::metallic_roughness(
                Texture::Constant(Vec3::new(0.7, 0.8, 0.9)),
                c(0.85),
                c(0.05),
                0.05,
            ),
        ),
        mk(
            "roughdielectric",
            MaterialKind::RoughDielectric {
                distribution: MicrofacetType::Ggx,
                alpha_u: c(0.3),
                alpha_v: c(0.3),
                eta: 1.5,
                reflect: c(1.0),
                transmit: c(1.0),
            },
        ),
        mk(
            "roughdielectric-beckmann",
            MaterialKind::RoughDielectric {
                distribution: MicrofacetType::Beckmann,
                alpha_u: c(0.2),
                alpha_v: c(0.2),
                eta: 1.33,
                reflect: c(1.0),
                transmit: c(1.0),
            },
        ),
    ]
}

fn wos() -> Vec<Vec3> {
    vec![
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(0.5, 0.3, 0.8).normalize(),
        Vec3::new(-0.9, 0.1, 0.2).normalize(),
        // from inside, for transmissive materials
        Vec3::new(0.3, -0.2, -0.7).normalize(),
    ]
}

#[test]
fn chi2_sample_matches_pdf() {
    for (name, mat) in all_materials() {
        let bsdf = mat.bsdf_at(Vec2::ZERO);
        for wo in wos() {
            if wo.z < 0.0 && !bsdf.transmits() {
                continue;
            }
            let mut rng = Pcg32::new(17, 3);
            let r = chi2_sphere(
                16,
                600_000,
                |_| {
                    let s = bsdf.sample(
                        wo,
                        rng.next_f32(),
                        Vec2::new(rng.next_f32(), rng.next_f32()),
                        TransportMode::Radiance,
                    )?;
                    (!s.delta).then_some(s.wi)
                },
                |wi| bsdf.pdf(wo, wi) as f64,
            );
            assert!(r.p_value > 1e-4, "{name} wo={wo:?}: {r:?}");
            if !bsdf.has_delta() {
                assert!(
                    (r.pdf_integral - r.success_fraction).abs() < 0.01,
                    "{name} wo={wo:?}: pdf integrates to {} but {} of samples succeed",
                    r.pdf_integral,
                    r.success_fraction
                );
            }
        }
    }
}

#[test]
fn sample_weight_is_eval_over_pdf() {
    for (name, mat) in all_materials() {
        let bsdf = mat.bsdf_at(Vec2::ZERO);
        let mut rng = Pcg32::new(5, 5);
        for wo in wos() {
            if wo.z < 0.0 && !bsdf.transmits() {
                continue;
            }
            for _ in 0..2000 {
                let Some(s) = bsdf.sample(
                    wo,
                    rng.next_f32(),
                    Vec2::new(rng.next_f32(), rng.next_f32()),
                    TransportMode::Radiance,
                ) else {
                    continue;
                };
                if s.delta {
                    continue;
                }
                let f = bsdf.eval(wo, s.wi, TransportMode::Radiance);
                let p = bsdf.pdf(wo, s.wi);
                assert!(
                    (p - s.pdf).abs() <= 1e-3 * p.max(1.0),
                    "{name}: pdf {p} vs {}",
                    s.pdf
                );
                let expect = f / p;
                assert!(
                    (expect - s.weight).abs().max_element() <= 1e-3 * expect.max_element().max(1.0),
                    "{name}: weight {:?} vs {:?}",
                    s.weight,
                    expect
                );
            }
        }
    }
}

/// `eval_pdf` is `eval` and `pdf` together, for every material and for directions on
/// both sides, with and without the two-sided mirroring of `SurfaceBsdf`.
#[test]
fn eval_pdf_is_eval_and_pdf() {
    let frame = crate::math::Frame::from_normal(Vec3::new(0.3, -0.2, 0.93).normalize());
    for (name, mat) in all_materials() {
        let bsdf = mat.bsdf_at(Vec2::ZERO);
        let mut rng = Pcg32::new(8, 1);
        for two_sided in [false, true] {
            let sb = SurfaceBsdf::new(frame, bsdf, two_sided);
            for wo in wos() {
                for _ in 0..200 {
                    let wi = crate::sampling::warp::square_to_uniform_sphere(Vec2::new(
                        rng.next_f32(),
                        rng.next_f32(),
                    ));
                    for mode in [TransportMode::Radiance, TransportMode::Importance] {
                        let (f, p) = bsdf.eval_pdf(wo, wi, mode);
                        assert_eq!(f, bsdf.eval(wo, wi, mode), "{name}");
                        assert_eq!(p, bsdf.pdf(wo, wi), "{name}");
                        let (f, p) = sb.eval_pdf(wo, wi, mode);
                        assert_eq!(f, sb.eval(wo, wi, mode), "{name}");
                        assert_eq!(p, sb.pdf(wo, wi), "{name}");
                    }
                }
            }
        }
    }
}

/// Directional albedo ∫ f cosθ dωi must not exceed 1 (and equals 1 for lossless
/// dielectrics, up to the energy the single-scattering microfacet model loses).
#[test]
fn white_furnace_energy_conservation() {
    for (name, mat) in all_materials() {
        let bsdf = mat.bsdf_at(Vec2::ZERO);
        for wo in wos() {
            if wo.z < 0.0 && !bsdf.transmits() {
                continue;
            }
            let mut rng = Pcg32::new(11, 7);
            let n = 200_000;
            let mut acc = Vec3::ZERO.as_dvec3();
            for _ in 0..n {
                if let Some(s) = bsdf.sample(
                    wo,
                    rng.next_f32(),
                    Vec2::new(rng.next_f32(), rng.next_f32()),
                    TransportMode::Importance,
                ) {
                    acc += s.weight.as_dvec3();
                }
            }
            let albedo = acc / n as f64;
            assert!(
                albedo.max_element() <= 1.01,
                "{name} wo={wo:?}: albedo {albedo:?}"
            );
            if name.starts_with("roughdielectric") {
                // R + T of a rough interface: 1 minus a few % of multiple scattering
                assert!(
                    albedo.min_element() > 0.85,
                    "{name} wo={wo:?}: albedo {albedo:?}"
                );
            }
            if name == "blend-glass" && wo.z > 0.0 {
                // 0.7 × the glass (R + T = 1 in importance transport) + 0.3 × the diffuse
                let want = (Vec3::splat(0.7) + Vec3::new(0.8, 0.5, 0.2) * 0.3).as_dvec3();
                assert!(
                    (albedo - want).abs().max_element() < 0.01,
                    "{name} wo={wo:?}: {albedo:?}"
                );
            }
            if name == "diffuse" {
                assert!(
                    (albedo - Vec3::new(0.8, 0.5, 0.2).as_dvec3())
                        .abs()
                        .max_element()
                        < 0.01
                );
            }
        }
    }
}

#[test]
fn reflection_is_reciprocal() {
    let mut rng = Pcg32::new(2, 9);
    for (name, mat) in all_materials() {
        let bsdf = mat.bsdf_at(Vec2::ZERO);
        if bsdf.transmits() {
            continue;
        }
        for _ in 0..500 {
            let a = crate::sampling::warp::square_to_uniform_hemisphere(Vec2::new(
                rng.next_f32(),
                rng.next_f32(),
            ));
            let b = crate::sampling::warp::square_to_uniform_hemisphere(Vec2::new(
                rng.next_f32(),
                rng.next_f32(),
            ));
            // eval includes cos(wi): f(a,b)·cos b / cos b == f(b,a)·cos a / cos a
            let fab = bsdf.eval(a, b, TransportMode::Radiance) / b.z;
            let fba = bsdf.eval(b, a, TransportMode::Radiance) / a.z;
            let tol = 1e-3 * fab.max_element().max(1e-3) + 1e-5;
            // rough plastic's table lookup is symmetric too, since t(cos) is applied to both
            assert!(
                (fab - fba).abs().max_element() < tol,
                "{name}: {fab:?} vs {fba:?}"
            );
        }
    }
}

#[test]
fn smooth_dielectric_conserves_energy() {
    let b = Bsdf::Dielectric {
        eta: 1.5,
        reflect: Vec3::ONE,
        transmit: Vec3::ONE,
    };
    for wo in wos() {
        let (r, ..) = microfacet::fresnel_dielectric(wo.z, 1.5);
        let sr = b
            .sample(wo, 0.0, Vec2::ZERO, TransportMode::Importance)
            .unwrap();
        let st = b
            .sample(wo, 0.999_999, Vec2::ZERO, TransportMode::Importance)
            .unwrap();
        assert!((sr.pdf - r).abs() < 1e-6);
        // importance transport: weight 1 for both lobes (the choice is by Fresnel)
        assert!((sr.weight - Vec3::ONE).abs().max_element() < 1e-6);
        if r < 1.0 {
            assert!((st.weight - Vec3::ONE).abs().max_element() < 1e-6);
            assert!(st.wi.z * wo.z < 0.0);
            // Snell's law
            let (eta_i, eta_t) = if wo.z > 0.0 { (1.0, 1.5) } else { (1.5, 1.0) };
            let si = (1.0 - wo.z * wo.z).sqrt();
            let st_ = (1.0 - st.wi.z * st.wi.z).sqrt();
            assert!((eta_i * si - eta_t * st_).abs() < 1e-4);
        }
    }
}

#[test]
fn rough_plastic_tables_are_plausible() {
    let mf = Microfacet::new(MicrofacetType::Ggx, 0.15, 0.15);
    let t = RoughPlasticTables::compute(&mf, 1.5);
    // normal incidence: 1 - F0 = 0.96 minus the masking of the transmitted ray
    assert!((t.lerp(1.0) - 0.96).abs() < 0.01, "{}", t.lerp(1.0));
    // grazing: visible microfacets face the viewer, so much still enters the coating
    assert!(t.lerp(0.0) < t.lerp(0.5) && t.lerp(0.5) < t.lerp(1.0));
    // internal diffuse reflectance: below the smooth interface's 0.6 (masking); its exact
    // value is pinned by `models_match_mitsuba`
    assert!(
        t.internal_reflectance > 0.4 && t.internal_reflectance < 0.6,
        "{}",
        t.internal_reflectance
    );
}

#[test]
fn two_sided_mirrors_back_hits() {
    let m = Material {
        name: "d".into(),
        kind: MaterialKind::Diffuse {
            reflectance: Texture::constant(0.5),
        },
        two_sided: true,
        normal_map: None,
        alpha: None,
    };
    let frame = crate::math::Frame::from_normal(Vec3::Z);
    let sb = SurfaceBsdf::new(frame, m.bsdf_at(Vec2::ZERO), true);
    let (wo, wi) = (Vec3::new(0.0, 0.0, -1.0), Vec3::new(0.0, 0.6, -0.8));
    assert!(sb.eval(wo, wi, TransportMode::Radiance).x > 0.0);
    let one = SurfaceBsdf::new(frame, m.bsdf_at(Vec2::ZERO), false);
    assert_eq!(one.eval(wo, wi, TransportMode::Radiance), Vec3::ZERO);
    let s = sb
        .sample(wo, 0.5, Vec2::new(0.3, 0.3), TransportMode::Radiance)
        .unwrap();
    assert!(s.wi.z < 0.0);
}

fn dir_deg(theta: f32, phi: f32) -> Vec3 {
    let (t, p) = (theta.to_radians(), phi.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

fn check_against_mitsuba(
    name: &str,
    bsdf: Bsdf,
    rows: &[super::mitsuba_values::Row],
    check_pdf: bool,
    rel_tol: f32,
) {
    for &((to, po), (ti, pi), f, p) in rows {
        let (wo, wi) = (dir_deg(to, po), dir_deg(ti, pi));
        let ours = bsdf.eval(wo, wi, TransportMode::Radiance);
        let theirs = Vec3::from_array(f);
        let tol = rel_tol * theirs.max_element() + 1e-6;
        assert!(
            (ours - theirs).abs().max_element() <= tol,
            "{name} ({to},{po})->({ti},{pi}): ours {ours:?} Mitsuba {theirs:?}"
        );
        if check_pdf {
            let op = bsdf.pdf(wo, wi);
            assert!(
                (op - p).abs() <= 2e-3 * p + 1e-6,
                "{name} pdf ({to},{po})->({ti},{pi}): {op} vs {p}"
            );
        }
    }
}

#[test]
fn models_match_mitsuba() {
    use super::mitsuba_values as mv;
    let c = |v: f32| Texture::constant(v);
    let rp = Material {
        name: "rp".into(),
        kind: Material::rough_plastic(
            MicrofacetType::Ggx,
            0.15,
            1.5,
            Texture::Constant(Vec3::new(0.885809, 0.698859, 0.666422)),
            c(1.0),
            false,
        ),
        two_sided: false,
        normal_map: None,
        alpha: None,
    };
    check_against_mitsuba(
        "roughplastic",
        rp.bsdf_at(Vec2::ZERO),
        mv::ROUGHPLASTIC_GGX_015,
        true,
        1e-3,
    );
    let rpb = Material {
        name: "rpb".into(),
        kind: Material::rough_plastic(
            MicrofacetType::Beckmann,
            0.4,
            1.5,
            Texture::constant(0.6),
            c(1.0),
            true,
        ),
        two_sided: false,
        normal_map: None,
        alpha: None,
    };
    // Beckmann: we sample D·cos rather than visible normals, so only eval is compared, and
    // Mitsuba's tables carry the error of its approximate (3 Newton steps) visible-normal
    // inversion: at 80° its value is 0.2% above the converged integral.
    check_against_mitsuba(
        "roughplastic-beckmann",
        rpb.bsdf_at(Vec2::ZERO),
        mv::ROUGHPLASTIC_BECKMANN_04_NL,
        false,
        4e-3,
    );
    let rc = Bsdf::RoughConductor {
        mf: Microfacet::new(MicrofacetType::Ggx, 0.1, 0.1),
        eta: Vec3::new(1.6575, 0.880405, 0.521244),
        k: Vec3::new(9.22381, 6.2695, 4.837),
        specular: Vec3::ONE,
    };
    check_against_mitsuba("roughconductor", rc, mv::ROUGHCONDUCTOR_AL_01, true, 1e-3);
    let pl = Material {
        name: "pl".into(),
        kind: MaterialKind::Plastic {
            eta: 1.5,
            diffuse: Texture::Constant(Vec3::new(0.5, 0.3, 0.9)),
            specular: c(1.0),
            nonlinear: false,
        },
        two_sided: false,
        normal_map: None,
        alpha: None,
    };
    check_against_mitsuba("plastic", pl.bsdf_at(Vec2::ZERO), mv::PLASTIC, true, 1e-3);
    let rd = Bsdf::RoughDielectric {
        mf: Microfacet::new(MicrofacetType::Ggx, 0.3, 0.3),
        eta: 1.5,
        reflect: Vec3::ONE,
        transmit: Vec3::ONE,
    };
    check_against_mitsuba(
        "roughdielectric",
        rd,
        mv::ROUGHDIELECTRIC_GGX_03,
        true,
        1e-3,
    );
}

/// Oren–Nayar's values (full model, ρ = 0.6, Mitsuba's α = 0.5, so σ = α/√2) written out
/// from the paper's equations with explicit angles (θ, φ, atan), independently of the
/// half-angle formulae in [`bsdf::oren_nayar`]; and the model is Lambert's as α → 0.
#[test]
fn rough_diffuse_is_oren_nayar() {
    let mat = |alpha: f32| Bsdf::RoughDiffuse {
        reflectance: Vec3::splat(0.6),
        sigma2: (alpha * std::f32::consts::FRAC_1_SQRT_2).powi(2),
        fast: false,
    };
    let rows = [
        ((0.0, 0.0), (0.0, 0.0), 1.7430090e-01),
        ((60.0, 0.0), (30.0, 0.0), 1.7166658e-01),
        ((30.0, 0.0), (70.0, 180.0), 5.1070987e-02),
        ((75.0, 10.0), (40.0, 100.0), 1.3581164e-01),
        ((20.0, 0.0), (85.0, 300.0), 1.5995013e-02),
    ];
    for ((to, po), (ti, pi), v) in rows {
        let (wo, wi) = (dir_deg(to, po), dir_deg(ti, pi));
        let ours = mat(0.5).eval(wo, wi, TransportMode::Radiance).x;
        assert!(
            (ours - v).abs() < 2e-4 * v,
            "({to},{po})->({ti},{pi}): {ours} vs {v}"
        );
        let lambert = 0.6 * wi.z / std::f32::consts::PI;
        let smooth = mat(1e-3).eval(wo, wi, TransportMode::Radiance).x;
        assert!((smooth - lambert).abs() < 1e-4, "{smooth} vs {lambert}");
    }
    // rougher is flatter: back-scattering brighter than forward at grazing view
    let (wo, back, fwd) = (dir_deg(70.0, 0.0), dir_deg(60.0, 0.0), dir_deg(60.0, 180.0));
    let b = mat(0.8);
    assert!(
        b.eval(wo, back, TransportMode::Radiance).x
            > 1.5 * b.eval(wo, fwd, TransportMode::Radiance).x
    );
}
