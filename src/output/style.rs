//! The look and order every writer shares: the operation colours (LightBurn's palette), the
//! cutting order of the parts on a sheet and the file names of a sheet's outputs. SVG, DXF, PNG and
//! G-code depend on this and on the job, never on each other.

use crate::layout::job::{Job, Operation, Sheet};

/// Stroke colour per operation: outer cut red, inner cut green, engrave blue, score orange.
pub const PALETTE: [(Operation, &str); 4] = [
    (Operation::OuterCut, "#FF0000"),
    (Operation::InnerCut, "#00E000"),
    (Operation::Engrave, "#0000FF"),
    (Operation::Score, "#FF8000"),
];

/// The stroke colour (`#RRGGBB`) of an operation, from [`PALETTE`].
pub fn colour_hex(op: Operation) -> &'static str {
    PALETTE
        .iter()
        .find(|(o, _)| *o == op)
        .map(|(_, c)| *c)
        .unwrap_or("#000000")
}

/// The stroke colour of an operation as `[r, g, b]`.
pub fn colour_rgb(op: Operation) -> [u8; 3] {
    let h = colour_hex(op);
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).unwrap_or(0);
    [byte(1), byte(3), byte(5)]
}

/// File stem for a sheet's outputs: `<job name>-sheet-<NN>`.
pub fn sheet_file_stem(job: &Job, sheet: &Sheet) -> String {
    format!("{}-sheet-{:02}", job.name, sheet.index)
}

/// Parts in cutting order: deepest nest first, then as listed.
pub fn cut_order(sheet: &Sheet) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..sheet.parts.len()).collect();
    idx.sort_by_key(|&i| std::cmp::Reverse(sheet.parts[i].nest_depth));
    idx
}
