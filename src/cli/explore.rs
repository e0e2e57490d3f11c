//! The flags of `buoyant explore`.

use std::path::PathBuf;

use clap::Args;

use super::values::{real, text, whole};
use super::{PoseArgs, StackArgs};

#[derive(Args)]
pub(crate) struct ExploreArgs {
    #[command(flatten)]
    pub(crate) pose: PoseArgs,
    /// Waterlines to sweep: FROM..TO/STEP in percent of the posed height.
    #[arg(
        long,
        default_value = "5..95/5",
        conflicts_with = "orientations",
        allow_hyphen_values = true,
        value_parser = text(),
    )]
    pub(crate) waterlines: String,
    /// Try this many up-directions (principal axes, resting faces of the convex hull, then an
    /// even spread) at --waterline (default 40%) and rank them by GM, instead of sweeping.
    #[arg(
        long,
        conflicts_with_all = ["up", "rotate"],
        allow_hyphen_values = true,
        value_parser = whole(1..=buoyant::explore::rank::MAX_ORIENTATIONS),
    )]
    pub(crate) orientations: Option<usize>,
    #[command(flatten)]
    pub(crate) stack: StackArgs,
    /// Pixel size of the fill variables (mm): coarse, for speed; `design` uses 2.
    #[arg(
        long,
        allow_hyphen_values = true,
        value_parser = real(),
        default_value_t = buoyant::explore::DEFAULT_PIXEL_MM,
    )]
    pub(crate) pixel: f64,
    /// Folder for explore.png and explore.json (the ranking writes only explore.json).
    #[arg(long, default_value = ".")]
    pub(crate) out: PathBuf,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub(crate) json: bool,
}
