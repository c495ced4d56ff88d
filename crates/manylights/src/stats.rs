//! Counters every stage updates while it works: rays traced by kind, and samples dropped.
//! Kept per thread (per tile) and summed at the end, so they cost no synchronisation.

/// Rays an integrator traced, by kind, and the samples it had to drop.
#[derive(Clone, Copy, Debug, Default)]
pub struct RayStats {
    pub camera_rays: u64,
    pub closest_rays: u64,
    pub shadow_rays: u64,
    /// Samples whose radiance was not finite (dropped, never written to the image).
    pub bad_samples: u64,
}

impl RayStats {
    pub fn add(&mut self, o: &RayStats) {
        self.camera_rays += o.camera_rays;
        self.closest_rays += o.closest_rays;
        self.shadow_rays += o.shadow_rays;
        self.bad_samples += o.bad_samples;
    }
    pub fn total_rays(&self) -> u64 {
        self.closest_rays + self.shadow_rays
    }
}
