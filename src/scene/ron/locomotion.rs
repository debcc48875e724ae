//! A grid's `locomotion` field: its clips and speed range, and the checks
//! that the grid can walk its rings (`bind::locomotion` does the walking).

use serde::Deserialize;

use super::Ref;
use crate::scene::Layout;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct LocomotionSpec {
    pub clips: Vec<Ref>,
    /// Range `(lo, hi)` of each ring's path speed, scene units a second.
    pub speed: [f64; 2],
}

impl LocomotionSpec {
    /// The problem, if a grid of this `layout`, `random_yaw` and playback
    /// `speed` range (given or not) cannot walk its rings.
    pub fn check(&self, layout: Layout, random_yaw: bool, speed: bool) -> Result<(), String> {
        let s = self.speed;
        if !(s[0].is_finite() && s[1].is_finite() && 0.0 <= s[0] && s[0] <= s[1]) {
            return Err(format!(
                "locomotion speed {s:?} is not a range (lo, hi) of finite speeds with 0 <= lo <= hi"
            ));
        }
        if layout != Layout::Rings {
            return Err(
                "locomotion needs `layout: Rings`: the cells walk along their rings".into(),
            );
        }
        if random_yaw {
            return Err(
                "locomotion needs the cells to face along their rings: leave random_yaw out".into(),
            );
        }
        if speed {
            return Err("with locomotion the playback rate follows each cell's path speed: leave `speed` out".into());
        }
        let max = crate::anim::blend::MAX_LAYERS;
        if self.clips.is_empty() || self.clips.len() > max {
            return Err(format!(
                "locomotion blends 1 to {max} clips; {} given",
                self.clips.len()
            ));
        }
        Ok(())
    }
}
