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
