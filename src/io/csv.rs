//! The CSV core of every data file: a header checked against the expected
//! columns, lines split and kept with their numbers, and the checks every
//! file shares (finite, bounded numbers; unique ids; not metres; not truncated).

use std::collections::HashSet;
use std::path::Path;

use crate::error::{Error, Result};

/// A field of the user's file as an error message shows it: whole up to 40
/// characters, else its start and its length (a megabyte field is not echoed).
pub fn shown(field: &str) -> String {
    const MAX: usize = 40;
    if field.chars().count() <= MAX {
        field.to_string()
    } else {
        let head: String = field.chars().take(MAX).collect();
        format!("{head}… ({} characters)", field.chars().count())
    }
}

/// The largest magnitude of any number in a data file (mm or deg): 10 km,
/// or 10^7 degrees. Anything larger is a corrupted field.
pub const MAX_VALUE: f64 = 1e7;

/// The longest pose id kinecal accepts (characters).
pub const MAX_ID_CHARS: usize = 200;

/// Below this every |coordinate| of a mm file looks like metres.
pub(crate) const METRES_SUSPECT: f64 = 5.0;

/// A pose id as kinecal's files accept it: not empty, at most
/// [`MAX_ID_CHARS`] characters, no control characters. `file`, `line` and
/// `column` name where it was read.
pub(crate) fn check_id(id: &str, file: &str, line: usize, column: &str) -> Result<()> {
    let err = |reason: String| Error::Data {
        file: file.to_string(),
        line,
        column: column.to_string(),
        reason,
    };
    if id.is_empty() {
        return Err(err("empty pose id".into()));
    }
    if id.chars().count() > MAX_ID_CHARS || id.chars().any(char::is_control) {
        return Err(err(format!(
            "pose id '{}': at most {MAX_ID_CHARS} characters, none of them control characters",
            shown(id)
        )));
    }
    Ok(())
}

/// A pose id from elsewhere (an import) that kinecal will write into its
/// files, which are split on `,` without quoting and skip lines starting
/// with `#`: [`check_id`], and no `,` nor a leading `#`, else the file
/// written could not be read back as it was meant.
pub(crate) fn check_id_to_write(id: &str, file: &str, line: usize, column: &str) -> Result<()> {
    check_id(id, file, line, column)?;
    if id.contains(',') || id.starts_with('#') {
        return Err(Error::Data {
            file: file.to_string(),
            line,
            column: column.to_string(),
            reason: format!(
                "pose id '{}': kinecal's files are separated by ',' and skip lines starting with '#'; an id may not hold a ',' nor start with '#'",
                shown(id)
            ),
        });
    }
    Ok(())
}

/// The text without a leading UTF-8 byte-order mark (spreadsheet exports
/// write one; it is not part of the first column's name).
pub(crate) fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// One parsed data line.
#[derive(Debug, Clone)]
pub(crate) struct Line {
    pub(crate) number: usize,
    pub(crate) fields: Vec<String>,
}

/// A parsed CSV table with its header.
#[derive(Debug)]
pub(crate) struct Table {
    pub(crate) file: String,
    pub(crate) columns: Vec<String>,
    pub(crate) lines: Vec<Line>,
}

/// Whether a raw line carries data (not blank, not a `#` comment).
pub(crate) fn is_data(raw: &str) -> bool {
    let t = raw.trim();
    !t.is_empty() && !t.starts_with('#')
}

pub(crate) fn split_fields(raw: &str) -> Vec<String> {
    raw.trim()
        .split(',')
        .map(|f| f.trim().to_string())
        .collect()
}

/// The pose ids of a file seen so far, for the duplicate check, in one of
/// two modes:
/// - *ordered*: while every id is greater (as a string) than the one before
///   (the zero-padded ids of a CAM toolpath, `t0000001` ...), no id can
///   repeat, and only the last is kept: constant memory for a streamed
///   toolpath of any length;
/// - *hashed*: a 64-bit hash of each id (deterministic SipHash), 8 bytes
///   per pose. Two different ids share a hash with probability about
///   n²/2^65 (3e-8 for 10^6 ids): such a pair is refused as a duplicate,
///   never let through.
///
/// A stream leaves the ordered mode at its first id out of order, after
/// [`IdSet::hash_all`] of the ids before it (read again from the file).
#[derive(Debug)]
pub(crate) struct IdSet {
    count: usize,
    last: Option<String>,
    hashes: Option<HashSet<u64>>,
}

impl Default for IdSet {
    /// The hashed mode (a file read whole).
    fn default() -> Self {
        IdSet {
            count: 0,
            last: None,
            hashes: Some(HashSet::new()),
        }
    }
}

fn id_hash(id: &str) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    id.hash(&mut h);
    h.finish()
}

impl IdSet {
    /// The ordered mode (a streamed file).
    pub(crate) fn ordered() -> Self {
        IdSet {
            count: 0,
            last: None,
            hashes: None,
        }
    }

    /// In the ordered mode, `id` is not greater than the last: the ids
    /// before it must be hashed ([`IdSet::hash_all`]) before it is inserted.
    pub(crate) fn breaks_order(&self, id: &str) -> bool {
        self.hashes.is_none() && self.last.as_deref().is_some_and(|l| id <= l)
    }

    /// Switches to the hashed mode with `ids`: every id recorded so far.
    pub(crate) fn hash_all<'a>(&mut self, ids: impl IntoIterator<Item = &'a str>) {
        let set: HashSet<u64> = ids.into_iter().map(id_hash).collect();
        self.count = set.len();
        self.hashes = Some(set);
    }

    /// Records `id`; false when it (or its hash) was seen before.
    pub(crate) fn insert(&mut self, id: &str) -> bool {
        let fresh = match &mut self.hashes {
            Some(h) => h.insert(id_hash(id)),
            None => {
                let fresh = self.last.as_deref().is_none_or(|l| id > l);
                if fresh {
                    self.last = Some(id.to_string());
                }
                fresh
            }
        };
        self.count += usize::from(fresh);
        fresh
    }

    /// The ids recorded.
    pub(crate) fn len(&self) -> usize {
        self.count
    }
}

impl Table {
    /// A table with the header on line `number`, checked against `expected`.
    pub(crate) fn with_header(
        file: &str,
        expected: &[String],
        raw: &str,
        number: usize,
    ) -> Result<Table> {
        let err = |column: &str, reason: String| Error::Data {
            file: file.to_string(),
            line: number,
            column: shown(column),
            reason,
        };
        let fields = split_fields(raw);
        for f in &fields {
            if !expected.contains(f) {
                return Err(err(
                    f,
                    format!("unknown column (expected: {})", expected.join(",")),
                ));
            }
        }
        for e in expected {
            if !fields.contains(e) {
                return Err(err(e, "missing column".into()));
            }
        }
        let mut seen = HashSet::new();
        for f in &fields {
            if !seen.insert(f) {
                return Err(err(f, "duplicate column".into()));
            }
        }
        Ok(Table {
            file: file.to_string(),
            columns: fields,
            lines: Vec::new(),
        })
    }

    /// Adds data line `number`; `last_unterminated` when it is the file's last
    /// line and has no newline (a truncated write).
    pub(crate) fn push(&mut self, raw: &str, number: usize, last_unterminated: bool) -> Result<()> {
        let fields = split_fields(raw);
        let n = self.columns.len();
        if fields.len() != n {
            let column = self
                .columns
                .get(fields.len().min(n - 1))
                .cloned()
                .unwrap_or_default();
            let reason = if last_unterminated && fields.len() < n {
                format!("truncated last line: {} of {n} fields", fields.len())
            } else {
                format!("{} fields, the header has {n}", fields.len())
            };
            return Err(Error::Data {
                file: self.file.clone(),
                line: number,
                column,
                reason,
            });
        }
        self.lines.push(Line { number, fields });
        Ok(())
    }

    pub(crate) fn empty_file(file: &str) -> Error {
        Error::File {
            file: file.to_string(),
            reason: "empty file: no header".into(),
        }
    }

    pub(crate) fn no_rows(file: &str) -> Error {
        Error::File {
            file: file.to_string(),
            reason: "no data rows".into(),
        }
    }

    pub(crate) fn parse(text: &str, file: &str, expected: &[String]) -> Result<Table> {
        let text = strip_bom(text);
        let ends_with_newline = text.ends_with('\n');
        let all: Vec<&str> = text.lines().collect();
        let mut table: Option<Table> = None;
        for (i, raw) in all.iter().enumerate().filter(|(_, r)| is_data(r)) {
            match table.as_mut() {
                None => table = Some(Table::with_header(file, expected, raw, i + 1)?),
                Some(t) => t.push(raw, i + 1, i + 1 == all.len() && !ends_with_newline)?,
            }
        }
        let table = table.ok_or_else(|| Table::empty_file(file))?;
        if table.lines.is_empty() {
            return Err(Table::no_rows(file));
        }
        Ok(table)
    }

    pub(crate) fn index(&self, column: &str) -> usize {
        self.columns
            .iter()
            .position(|c| c == column)
            .expect("checked by parse")
    }

    pub(crate) fn text<'a>(&self, line: &'a Line, column: &str) -> &'a str {
        &line.fields[self.index(column)]
    }

    /// A finite number, or None for an empty field when `optional`.
    pub(crate) fn number(&self, line: &Line, column: &str, optional: bool) -> Result<Option<f64>> {
        let s = self.text(line, column);
        let err = |reason: String| Error::Data {
            file: self.file.clone(),
            line: line.number,
            column: column.into(),
            reason,
        };
        if s.is_empty() {
            return if optional {
                Ok(None)
            } else {
                Err(err("empty value".into()))
            };
        }
        parse_value(s).map(Some).map_err(err)
    }

    pub(crate) fn required(&self, line: &Line, column: &str) -> Result<f64> {
        Ok(self.number(line, column, false)?.expect("required"))
    }

    pub(crate) fn id(&self, line: &Line) -> Result<String> {
        let s = self.text(line, "pose");
        check_id(s, &self.file, line.number, "pose")?;
        Ok(s.to_string())
    }

    /// The pose id of a line, refusing one already seen in this file.
    pub(crate) fn unique_id(&self, line: &Line, seen: &mut IdSet) -> Result<String> {
        let id = self.id(line)?;
        if !seen.insert(&id) {
            return Err(Error::Data {
                file: self.file.clone(),
                line: line.number,
                column: "pose".into(),
                reason: format!("duplicate pose '{}'", shown(&id)),
            });
        }
        Ok(id)
    }

    /// Refuses a file whose mm columns all look like metres (`max` is the
    /// largest |value| among them; `line` the first data line).
    pub(crate) fn check_not_metres(&self, columns: &[String], max: f64, line: usize) -> Result<()> {
        check_not_metres(&self.file, columns, max, line)
    }
}

/// A finite number of a field, within ±[`MAX_VALUE`]; the reason otherwise.
pub(crate) fn parse_value(s: &str) -> std::result::Result<f64, String> {
    let v: f64 = s
        .parse()
        .map_err(|_| format!("'{}' is not a number", shown(s)))?;
    if !v.is_finite() {
        return Err(format!("'{}' is not finite", shown(s)));
    }
    if v.abs() > MAX_VALUE {
        return Err(format!(
            "{}: beyond ±{MAX_VALUE:e} (no robot coordinate, mm or deg, is that large)",
            shown(s)
        ));
    }
    Ok(v)
}

/// Refuses mm columns `columns` of `file` whose largest |value| `max` is
/// below [`METRES_SUSPECT`]: they look like metres (`line`: the first data line).
pub(crate) fn check_not_metres(
    file: &str,
    columns: &[String],
    max: f64,
    line: usize,
) -> Result<()> {
    if max > 0.0 && max < METRES_SUSPECT {
        return Err(Error::Data {
            file: file.to_string(),
            line,
            column: columns.join(","),
            reason: format!("every |value| is below {METRES_SUSPECT} (largest {max}): these look like metres, mm are expected"),
        });
    }
    Ok(())
}

pub(crate) fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::Io {
        path: path.display().to_string(),
        cause: e,
    })
}

/// Writes `content` to `path`, refusing to overwrite an existing file unless `force`.
pub fn write_new(path: &Path, content: &str, force: bool) -> Result<()> {
    if path.exists() && !force {
        return Err(Error::Exists {
            path: path.display().to_string(),
        });
    }
    // written beside and renamed over: an interrupted write never truncates the old file
    let tmp = crate::io::stream::partial_path(path);
    std::fs::write(&tmp, content)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            Error::Io {
                path: path.display().to_string(),
                cause: e,
            }
        })
}
