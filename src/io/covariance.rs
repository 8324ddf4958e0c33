//! The posterior covariance file of `identify --covariance` (CSV): a
//! `parameter` column, then one column per source error, canonical names in
//! both, values in mm and rad products (the units inside the code).

use nalgebra::DMatrix;

use crate::error::{Error, Result};
use crate::robot::Model;

/// Formats an n x n covariance of the source errors of `model`.
pub fn format_covariance(model: &Model, cov: &DMatrix<f64>) -> String {
    let mut s = String::from("parameter");
    for p in &model.parameters {
        s.push(',');
        s.push_str(&p.name);
    }
    s.push('\n');
    for (i, p) in model.parameters.iter().enumerate() {
        s.push_str(&p.name);
        for j in 0..model.n_parameters() {
            s.push_str(&format!(",{:.12e}", cov[(i, j)]));
        }
        s.push('\n');
    }
    s
}

/// Parses a covariance file; `file` names it in errors. Columns and rows are
/// matched by name; every source error must be there once; the matrix must be
/// finite and symmetric.
pub fn parse_covariance(model: &Model, text: &str, file: &str) -> Result<DMatrix<f64>> {
    let bad = |line: usize, reason: String| Error::File {
        file: format!("{file}:{line}"),
        reason,
    };
    let text = super::csv::strip_bom(text);
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| bad(1, "empty covariance file".into()))?;
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    if cols.first() != Some(&"parameter") {
        return Err(bad(1, "the first column must be 'parameter'".into()));
    }
    let n = model.n_parameters();
    let mut col_index = Vec::with_capacity(cols.len() - 1);
    for c in &cols[1..] {
        let i = model.parameter_index(c).ok_or_else(|| {
            bad(
                1,
                format!("column '{c}' is no source error of {}", model.name),
            )
        })?;
        if col_index.contains(&i) {
            return Err(bad(1, format!("column '{c}' appears twice")));
        }
        col_index.push(i);
    }
    if col_index.len() != n {
        return Err(bad(
            1,
            format!(
                "{} columns of source errors, the robot has {n}",
                col_index.len()
            ),
        ));
    }
    let mut cov = DMatrix::from_element(n, n, f64::NAN);
    let mut seen = vec![false; n];
    for (k, line) in lines {
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if fields.len() != cols.len() {
            return Err(bad(
                k + 1,
                format!("{} fields, the header has {}", fields.len(), cols.len()),
            ));
        }
        let i = model
            .parameter_index(fields[0])
            .ok_or_else(|| bad(k + 1, format!("row '{}' is no source error", fields[0])))?;
        if seen[i] {
            return Err(bad(k + 1, format!("row '{}' appears twice", fields[0])));
        }
        seen[i] = true;
        for (c, f) in fields[1..].iter().enumerate() {
            let v: f64 = f
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| {
                    bad(
                        k + 1,
                        format!("column {}: '{f}' is not a finite number", c + 2),
                    )
                })?;
            cov[(i, col_index[c])] = v;
        }
    }
    if let Some(i) = seen.iter().position(|s| !s) {
        return Err(bad(0, format!("no row for '{}'", model.parameters[i].name)));
    }
    let scale = cov.iter().fold(0.0f64, |a, b| a.max(b.abs())).max(1e-300);
    for i in 0..n {
        for j in 0..i {
            if (cov[(i, j)] - cov[(j, i)]).abs() > 1e-9 * scale {
                return Err(bad(
                    0,
                    format!(
                        "not symmetric at ({}, {})",
                        model.parameters[i].name, model.parameters[j].name
                    ),
                ));
            }
        }
        if cov[(i, i)] < 0.0 {
            return Err(bad(
                0,
                format!("negative variance of '{}'", model.parameters[i].name),
            ));
        }
    }
    // a covariance has no negative variance in any direction (to the
    // rounding of the file's digits)
    let eig = cov.clone().symmetric_eigen();
    let (k, low) =
        eig.eigenvalues
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |(k, m), (i, &v)| if v < m { (i, v) } else { (k, m) },
            );
    let high = eig.eigenvalues.amax();
    if low < -1e-9 * high {
        let v = eig.eigenvectors.column(k);
        let i = v.iamax();
        return Err(bad(
            0,
            format!(
                "not positive semi-definite: eigenvalue {low:.3e} (largest {high:.3e}), along '{}' most: not a covariance",
                model.parameters[i].name
            ),
        ));
    }
    Ok(cov)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_covariance_survives_the_file_and_bad_files_are_refused() {
        let m = crate::robot::builtin::load_robot("6r").unwrap();
        let n = m.n_parameters();
        let a = crate::linalg::random_matrix(n, n, 4);
        let cov = &a * a.transpose();
        let text = format_covariance(&m, &cov);
        let back = parse_covariance(&m, &text, "c.csv").unwrap();
        assert!((back - &cov).abs().max() < 1e-9 * cov.abs().max());
        let e = parse_covariance(&m, "x\n", "c.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("parameter"), "{e}");
        let cut: String = text.lines().take(3).collect::<Vec<_>>().join("\n");
        let e = parse_covariance(&m, &cut, "c.csv").unwrap_err().to_string();
        assert!(e.contains("no row"), "{e}");
        let nan = text.replacen("e", "x", 40);
        assert!(parse_covariance(&m, &nan, "c.csv").is_err());
        // symmetric, positive diagonal, yet a negative variance along a direction
        let mut indefinite = DMatrix::<f64>::identity(n, n);
        indefinite[(0, 1)] = 2.0;
        indefinite[(1, 0)] = 2.0;
        let text = format_covariance(&m, &indefinite);
        let e = parse_covariance(&m, &text, "c.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("positive semi-definite") && e.contains(&m.parameters[0].name),
            "{e}"
        );
        // a rank-deficient covariance (a posterior of unidentified directions) is one
        let b = crate::linalg::random_matrix(n, 5, 6);
        let low_rank = &b * b.transpose();
        parse_covariance(&m, &format_covariance(&m, &low_rank), "c.csv").unwrap();
    }
}
