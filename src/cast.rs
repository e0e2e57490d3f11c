//! Casting dense material into a pocket with an integrated mold (paper Sec. 8.2).

use crate::Result;
use crate::load::{DesignContext, Plan};
use crate::lp::Infeasible;
use crate::profiles::CastMaterial;

/// Plan a cast pocket and its mold for `ctx` with `material`.
pub fn plan(
    ctx: &DesignContext,
    material: &CastMaterial,
) -> Result<std::result::Result<Plan, Infeasible>> {
    let _ = (ctx, material);
    Err(crate::Error::Invalid("--load cast is being built".into()))
}
