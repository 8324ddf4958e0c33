//! The identification Jacobian as a CSV file (`kinecal jacobian`).

use std::fmt::Write as _;

use nalgebra::DMatrix;

use crate::robot::{Model, Unit};

/// The pose-error components of one pose's six rows, with their units.
pub const ROW_COMPONENTS: [&str; 6] = [
    "dx_mm", "dy_mm", "dz_mm", "dthx_rad", "dthy_rad", "dthz_rad",
];

/// `H` (6N x n, Eq. (27)) as CSV: one line per row, `pose,component`, then a
/// column per source error named `{parameter}_per_{mm|rad}`; an entry is the
/// row's unit (mm or rad) per the parameter's unit. `ids` name the poses.
pub fn format_jacobian(model: &Model, ids: &[String], h: &DMatrix<f64>) -> String {
    let mut s = String::from("pose,component");
    for p in &model.parameters {
        let unit = match p.unit {
            Unit::Mm => "mm",
            Unit::Rad => "rad",
        };
        let _ = write!(s, ",{}_per_{unit}", p.name);
    }
    s.push('\n');
    for (k, id) in ids.iter().enumerate() {
        for (row, component) in ROW_COMPONENTS.iter().enumerate() {
            let _ = write!(s, "{id},{component}");
            for c in 0..h.ncols() {
                let _ = write!(s, ",{:.12e}", h[(6 * k + row, c)]);
            }
            s.push('\n');
        }
    }
    s
}
