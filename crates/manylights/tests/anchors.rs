//! The reference path tracer against Mitsuba 3's references of the anchor scenes: image
//! means within 1% per channel, and relMSE no worse than Mitsuba's own path tracer at the
//! same sample count (its figures are in scenes/cbox/PROVENANCE.md).

mod common;
use common::*;
use manylights::image::compare;

fn check(scene: &str, reference: &str, spp: u32, max_rel_mse: f64) {
    let s = load(scene);
    let r = path_trace(&s, spp, 1);
    assert_eq!(r.stats.bad_samples, 0);
    let st = compare(&r.rgb, &common::reference(reference)).unwrap();
    eprintln!(
        "{scene} @ {spp} spp in {:.1} s: relMSE {:.3e}, mean ratio {:?}",
        r.seconds, st.rel_mse, st.mean_ratio
    );
    for c in st.mean_ratio {
        assert!(
            (c - 1.0).abs() < 0.01,
            "{scene}: mean ratio {:?}",
            st.mean_ratio
        );
    }
    assert!(
        st.rel_mse <= max_rel_mse,
        "{scene}: relMSE {} > {}",
        st.rel_mse,
        max_rel_mse
    );
}

#[test]
fn diffuse_cornell_box_matches_mitsuba() {
    // Mitsuba 3 path tracer at 1024 spp: 3.0e-4
    check(
        "scenes/cbox/cbox.xml",
        "scenes/cbox/ref/cbox.exr",
        1024,
        3.0e-4,
    );
}

#[test]
fn glossy_cornell_box_matches_mitsuba() {
    // Mitsuba 3 path tracer at 1024 spp: 1.5e-3
    check(
        "scenes/cbox/cbox-glossy.xml",
        "scenes/cbox/ref/cbox-glossy.exr",
        1024,
        1.5e-3,
    );
}

#[test]
fn many_light_cornell_box_matches_mitsuba() {
    // Mitsuba 3 path tracer at 256 spp: 1.1e-2
    check(
        "scenes/cbox/cbox-manylights.xml",
        "scenes/cbox/ref/cbox-manylights.exr",
        256,
        1.1e-2,
    );
}

#[test]
fn bitterli_cornell_box_matches_his_mitsuba_render() {
    let s = load("scenes/bitterli-cornell/scene_v3.xml");
    let r = path_trace(&s, 16, 1);
    let ours = r.rgb.downsample(4);
    let st = compare(
        &ours,
        &reference("scenes/bitterli-cornell/ref/mitsuba3_scene_v3_256.exr"),
    )
    .unwrap();
    eprintln!(
        "bitterli: relMSE {:.3e} (4×4 means), mean ratio {:?}",
        st.rel_mse, st.mean_ratio
    );
    for c in st.mean_ratio {
        assert!((c - 1.0).abs() < 0.01, "mean ratio {:?}", st.mean_ratio);
    }
    // the shipped render's own noise dominates this figure (ours at 16 spp, 4×4 means, is
    // far below it)
    assert!(st.rel_mse < 2e-3, "relMSE {}", st.rel_mse);
}
