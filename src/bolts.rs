//! Embedded steel bolts (paper Sec. 8.1).

use crate::Result;
use crate::load::{DesignContext, Plan};
use crate::lp::Infeasible;
use crate::profiles::BoltType;

/// Plan bolt positions.
pub fn plan(
    ctx: &DesignContext,
    material: &BoltType,
) -> Result<std::result::Result<Plan, Infeasible>> {
    let _ = (ctx, material);
    Err(crate::Error::Invalid("--load bolts is being built".into()))
}
