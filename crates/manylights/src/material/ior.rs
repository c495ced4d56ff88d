//! Named indices of refraction: Mitsuba's dielectric table, and RGB complex IORs of common
//! metals (spectral data integrated against the sRGB primaries, as Mitsuba's and Tungsten's
//! RGB modes use them).

use glam::Vec3;

/// Real IOR of a named dielectric (Mitsuba's `lookup_ior` names).
pub fn dielectric(name: &str) -> Option<f32> {
    let v = match name.to_ascii_lowercase().as_str() {
        "vacuum" => 1.0,
        "helium" => 1.000036,
        "hydrogen" => 1.000132,
        "air" => 1.000277,
        "carbon dioxide" => 1.00045,
        "water" => 1.3330,
        "acetone" => 1.36,
        "ethanol" => 1.361,
        "carbon tetrachloride" => 1.461,
        "glycerol" => 1.4729,
        "benzene" => 1.501,
        "silicone oil" => 1.52045,
        "bromine" => 1.661,
        "water ice" => 1.31,
        "fused quartz" => 1.458,
        "pyrex" => 1.470,
        "acrylic glass" => 1.49,
        "polypropylene" => 1.49,
        "bk7" => 1.5046,
        "sodium chloride" => 1.544,
        "amber" => 1.55,
        "pet" => 1.5750,
        "diamond" => 2.419,
        _ => return None,
    };
    Some(v)
}

/// RGB (eta, k) of a named conductor. `none` is a perfect mirror.
pub fn conductor(name: &str) -> Option<(Vec3, Vec3)> {
    let (e, k) = match name {
        "none" => ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
        "Ag" => (
            [0.155265, 0.116723, 0.138381],
            [4.828343, 3.122246, 2.146950],
        ),
        "Al" => (
            [1.657460, 0.880369, 0.521229],
            [9.223869, 6.269523, 4.837001],
        ),
        "Au" => (
            [0.143119, 0.374957, 1.442479],
            [3.983160, 2.385721, 1.603215],
        ),
        "Cu" => (
            [0.200438, 0.924033, 1.102212],
            [3.912949, 2.452848, 2.142188],
        ),
        "CuZn" => ([0.444, 0.527, 1.094], [3.695, 2.765, 1.829]),
        "Cr" => (
            [4.369685, 2.916771, 1.654701],
            [5.206434, 4.231365, 3.754947],
        ),
        "Fe" => (
            [2.911400, 2.949742, 2.584741],
            [3.089200, 2.931800, 2.767000],
        ),
        "Ti" => (
            [2.757000, 2.513000, 2.231000],
            [3.867000, 3.404000, 3.009000],
        ),
        "W" => (
            [4.368000, 3.500000, 2.999000],
            [3.480000, 2.728000, 2.570000],
        ),
        "Hg" => (
            [2.392000, 1.435000, 0.907000],
            [6.309000, 4.370000, 3.401000],
        ),
        "Ni" => (
            [1.988000, 1.829000, 1.676000],
            [3.748000, 3.264000, 2.774000],
        ),
        "Pt" => (
            [2.374000, 2.073000, 1.794000],
            [4.266000, 3.708000, 3.166000],
        ),
        _ => return None,
    };
    Some((Vec3::from_array(e), Vec3::from_array(k)))
}
