use super::*;
use crate::sampling::SamplerKind;

/// A scene file's sampler: Mitsuba's independent one is ours, its (0,2)-sequence and its
/// stratified ones are rendered with our Sobol, and an unknown name leaves the renderer's
/// default with a warning that gives file:line.
#[test]
fn sampler_types_map_to_ours() {
    let dir = std::env::temp_dir().join(format!("ml-mts-sampler-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (ty, want, warns) in [
        ("independent", Some(SamplerKind::Independent), false),
        ("ldsampler", Some(SamplerKind::Sobol), false),
        ("multijitter", Some(SamplerKind::Sobol), false),
        ("fancy", None, true),
    ] {
        let p = dir.join(format!("{ty}.xml"));
        std::fs::write(
            &p,
            format!(
                "<scene version=\"3.0.0\">\n<sensor type=\"perspective\">\n\
                 <sampler type=\"{ty}\"><integer name=\"sample_count\" value=\"4\"/></sampler>\n\
                 </sensor>\n</scene>\n"
            ),
        )
        .unwrap();
        let d = load(&p, &LoadOptions::default()).unwrap();
        assert_eq!(d.integrator.sampler, want, "{ty}");
        let w: Vec<String> = d.warnings.iter().map(|w| w.to_string()).collect();
        let named = w
            .iter()
            .any(|w| w.contains(&format!("{ty}.xml:3")) && w.contains(ty));
        assert_eq!(named, warns, "{ty}: {w:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The wrapper BSDFs without what they need are errors naming the file and line; with it
/// they load without warnings, onto the right kinds.
#[test]
fn wrapper_bsdfs_load_or_say_what_is_missing() {
    let dir = std::env::temp_dir().join(format!("ml-mts-wrappers-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = |name: &str, bsdf: &str| {
        let p = dir.join(format!("{name}.xml"));
        std::fs::write(
            &p,
            format!(
                "<scene version=\"3.0.0\">\n<shape type=\"sphere\">\n{bsdf}\n</shape>\n</scene>\n"
            ),
        )
        .unwrap();
        load(&p, &LoadOptions::default())
    };
    let diffuse = "<bsdf type=\"diffuse\"/>";
    for (name, bsdf, err) in [
        (
            "blend1",
            format!("<bsdf type=\"blendbsdf\">{diffuse}</bsdf>"),
            "two nested",
        ),
        (
            "bump0",
            format!("<bsdf type=\"bumpmap\">{diffuse}</bsdf>"),
            "height texture",
        ),
        (
            "normal0",
            format!("<bsdf type=\"normalmap\">{diffuse}</bsdf>"),
            "'normalmap'",
        ),
    ] {
        let e = scene(name, &bsdf).expect_err(name).to_string();
        assert!(
            e.contains(&format!("{name}.xml:3")) && e.contains(err),
            "{e}"
        );
    }
    for (name, bsdf, kind) in [
        (
            "blend2",
            format!("<bsdf type=\"blendbsdf\"><float name=\"weight\" value=\"0.2\"/>{diffuse}<bsdf type=\"conductor\"/></bsdf>"),
            "blendbsdf",
        ),
        ("rough", "<bsdf type=\"roughdiffuse\"><float name=\"alpha\" value=\"0.3\"/></bsdf>".to_string(), "roughdiffuse"),
        ("mask", format!("<bsdf type=\"mask\"><float name=\"opacity\" value=\"0.3\"/>{diffuse}</bsdf>"), "diffuse"),
    ] {
        let d = scene(name, &bsdf).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            d.warnings.iter().all(|w| !w.message.contains("bsdf")),
            "{name}: {:?}",
            d.warnings
        );
        let m = d.materials.last().expect("a material");
        assert_eq!(m.type_name(), kind, "{name}");
        assert_eq!(m.alpha.is_some(), name == "mask", "{name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
