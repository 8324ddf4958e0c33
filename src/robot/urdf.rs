//! Serial arms from URDF (parsed with `roxmltree`).
//!
//! The chain runs from a named base link to a named tip link (the flange).
//! Fixed joints are merged into the transform around them, revolute and
//! continuous joints turn about their `axis`, prismatic ones slide along it;
//! any other joint type on the chain (floating, planar) is refused by name.
//! URDF lengths are metres and are converted to mm. Link masses
//! (`<inertial>`) are read for the compliance model (merged through fixed
//! joints).
//!
//! What URDF cannot say — the tracker-to-base and flange-to-target
//! transforms, the measurement kind — comes from a `<kinecal>` element at the
//! top level of the robot (ignored by other URDF tools):
//! ```xml
//! <kinecal base_link="base_link" tip_link="flange" kind="pose">
//!   <base xyz="0 0 0" rpy="0 0 0" estimate="true"/>   <!-- mm, rad -->
//!   <tool xyz="0 0 93" rpy="0 0 -1.5708" estimate="true"/>
//!   <point xyz="0 0 0"/>                              <!-- mm, for position / points -->
//! </kinecal>
//! ```
//! `base_link` and `tip_link` may also be given by the caller (they override).
//!
//! Refused, naming the joint or link: a `<limit>` bound that is not a
//! number, one bound alone, or `lower >= upper` (a `<limit>` with neither
//! bound gives no limits); a `<mass value>` that is not a finite mass of 0
//! to 1e4 kg; two moving joints of one name once made a column name
//! (letters, digits, `_`), or one whose command column would be a data
//! column (as for a D-H table, [`super::dh`]); reflector points that
//! coincide, or (kind `points`) lie on one line. Every joint's home is 0
//! (the URDF zero configuration), which need not lie within its limits.

use nalgebra::{Point3, Vector3};

use super::description::{check_command_names, check_limits};
use super::dh::{check_mass, measurement_block, rpy_matrix, SerialParts};
use super::{Joint, JointKind, LinkMass, Model};
use crate::error::{Error, Result};
use crate::se3::{pose_from_parts, Pose};

fn bad(file: &str, reason: impl Into<String>) -> Error {
    Error::File {
        file: file.to_string(),
        reason: reason.into(),
    }
}

fn parse_vec(s: Option<&str>, file: &str, what: &str) -> Result<Vector3<f64>> {
    let Some(s) = s else {
        return Ok(Vector3::zeros());
    };
    let v: Vec<f64> = s
        .split_whitespace()
        .map(|x| x.parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| bad(file, format!("{what}: '{s}' is not three numbers")))?;
    if v.len() != 3 || !v.iter().all(|x| x.is_finite() && x.abs() <= 1e5) {
        return Err(bad(
            file,
            format!("{what}: '{s}' is not three finite numbers of at most 1e5"),
        ));
    }
    Ok(Vector3::new(v[0], v[1], v[2]))
}

/// The `<kinecal>` element's lengths are mm while the rest of a URDF is in
/// metres: vectors `v` that are not all zero but all below 1 mm (a tool
/// offset of 0.107 mm, reflectors 0.1 mm apart) are metres written there.
fn kinecal_block_in_mm(v: &[Vector3<f64>], file: &str, what: &str) -> Result<()> {
    let field = format!("{what} (the <kinecal> element is in mm, the joints in metres)");
    super::description::check_lengths_in_mm(v, &field).map_err(|e| bad(file, e.to_string()))
}

/// `<origin xyz rpy>` of a node as a pose (xyz scaled by `scale`).
fn origin(node: Option<roxmltree::Node>, scale: f64, file: &str, what: &str) -> Result<Pose> {
    let Some(o) = node else {
        return Ok(Pose::identity());
    };
    let xyz = parse_vec(o.attribute("xyz"), file, &format!("{what} xyz"))? * scale;
    let rpy = parse_vec(o.attribute("rpy"), file, &format!("{what} rpy"))?;
    Ok(pose_from_parts(&rpy_matrix(rpy.x, rpy.y, rpy.z), &xyz))
}

fn child<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.children().find(|c| c.has_tag_name(tag))
}

/// A rotation taking `z` to the unit vector `a`.
fn z_to(a: &Vector3<f64>) -> nalgebra::Matrix3<f64> {
    let z = Vector3::z();
    let c = z.dot(a);
    let v = z.cross(a);
    if v.norm() < 1e-12 {
        if c > 0.0 {
            nalgebra::Matrix3::identity()
        } else {
            crate::se3::rot_x(std::f64::consts::PI)
        }
    } else {
        crate::se3::exp_so3(&(v.normalize() * v.norm().atan2(c)))
    }
}

/// The `lower`/`upper` of a joint's `<limit>` (rad or m): None when it
/// gives neither; a bound that is not a number, one bound alone or
/// `lower >= upper` is refused, naming the joint and the attribute.
fn limit(l: roxmltree::Node, file: &str, joint: &str, kind: JointKind) -> Result<Option<[f64; 2]>> {
    let bound = |a: &str| -> Result<Option<f64>> {
        let Some(s) = l.attribute(a) else {
            return Ok(None);
        };
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(bad(
                file,
                format!("joint '{joint}' <limit {a}=\"{s}\">: not a finite number"),
            )),
        }
    };
    match (bound("lower")?, bound("upper")?) {
        (None, None) => Ok(None),
        (Some(lo), Some(hi)) => {
            let unit = if kind == JointKind::Prismatic { "m" } else { "rad" };
            check_limits(&format!("joint '{joint}' <limit lower upper>"), [lo, hi], unit)
                .map_err(|e| bad(file, e.to_string()))?;
            Ok(Some([lo, hi]))
        }
        (lo, _) => Err(bad(
            file,
            format!(
                "joint '{joint}' <limit>: gives {} but not {}: give both (or neither, for no limits)",
                if lo.is_some() { "lower" } else { "upper" },
                if lo.is_some() { "upper" } else { "lower" }
            ),
        )),
    }
}

/// Builds a [`Model`] from URDF text. `base_link`/`tip_link` override the
/// `<kinecal>` element's; `file` names the file in errors.
pub fn from_urdf(
    text: &str,
    file: &str,
    base_link: Option<&str>,
    tip_link: Option<&str>,
) -> Result<Model> {
    let doc = roxmltree::Document::parse(text).map_err(|e| bad(file, format!("not XML: {e}")))?;
    let robot = doc.root_element();
    if !robot.has_tag_name("robot") {
        return Err(bad(file, "the root element is not <robot>"));
    }
    let name = robot.attribute("name").unwrap_or("urdf").to_string();
    let kc = child(robot, "kinecal");
    let base_link = base_link
        .or_else(|| kc.and_then(|k| k.attribute("base_link")))
        .ok_or_else(|| bad(file, "no base link named (<kinecal base_link=…>)"))?;
    let tip_link = tip_link
        .or_else(|| kc.and_then(|k| k.attribute("tip_link")))
        .ok_or_else(|| bad(file, "no tip link named (<kinecal tip_link=…>)"))?;
    let links: Vec<roxmltree::Node> = robot
        .children()
        .filter(|c| c.has_tag_name("link"))
        .collect();
    let link = |n: &str| {
        links
            .iter()
            .find(|l| l.attribute("name") == Some(n))
            .copied()
    };
    for l in [base_link, tip_link] {
        if link(l).is_none() {
            return Err(bad(file, format!("no link named '{l}'")));
        }
    }
    let joints: Vec<roxmltree::Node> = robot
        .children()
        .filter(|c| c.has_tag_name("joint"))
        .collect();
    // walk from the tip up to the base through each link's parent joint
    let mut chain = Vec::new();
    let mut cur = tip_link.to_string();
    while cur != base_link {
        let j = joints
            .iter()
            .find(|j| child(**j, "child").and_then(|c| c.attribute("link")) == Some(cur.as_str()))
            .ok_or_else(|| {
                bad(
                    file,
                    format!(
                        "link '{cur}' has no parent joint: '{tip_link}' is not below '{base_link}'"
                    ),
                )
            })?;
        chain.push(*j);
        cur = child(*j, "parent")
            .and_then(|p| p.attribute("link"))
            .ok_or_else(|| {
                bad(
                    file,
                    format!(
                        "joint '{}' has no parent link",
                        j.attribute("name").unwrap_or("?")
                    ),
                )
            })?
            .to_string();
        if chain.len() > joints.len() {
            return Err(bad(file, "the joint tree has a cycle"));
        }
    }
    chain.reverse();
    // mass and COM (mm) of a link in its own frame
    let inertial = |l: &str| -> Result<Option<(f64, Vector3<f64>)>> {
        let Some(node) = link(l) else { return Ok(None) };
        let Some(i) = child(node, "inertial") else {
            return Ok(None);
        };
        let m: f64 = child(i, "mass")
            .and_then(|m| m.attribute("value"))
            .and_then(|v| v.trim().parse().ok())
            .ok_or_else(|| {
                bad(
                    file,
                    format!("link '{l}': <inertial> without a numeric <mass value>"),
                )
            })?;
        check_mass(&format!("link '{l}' <inertial>"), m).map_err(|e| bad(file, e.to_string()))?;
        let o = origin(
            child(i, "origin"),
            1000.0,
            file,
            &format!("link '{l}' inertial origin"),
        )?;
        Ok(Some((m, o.translation.vector)))
    };
    let mut out_joints = Vec::new();
    // the URDF name of each moving joint (its Joint name is sanitised)
    let mut urdf_names = Vec::new();
    let mut transforms = Vec::new();
    let mut links_mass: Vec<(f64, Vector3<f64>)> = Vec::new();
    let mut has_mass = true;
    // pending: the current link frame's pose relative to the last joint frame (after its displacement)
    let mut pending = Pose::identity();
    // R_a of the previous moving joint (joint frame = link frame * R_a)
    for j in &chain {
        let jname = j.attribute("name").unwrap_or("?");
        let jtype = j.attribute("type").unwrap_or("");
        let o = origin(
            child(*j, "origin"),
            1000.0,
            file,
            &format!("joint '{jname}' origin"),
        )?;
        let child_link = child(*j, "child")
            .and_then(|c| c.attribute("link"))
            .unwrap_or("");
        match jtype {
            "fixed" => {
                pending *= o;
                // merge the child's mass into the last moving link
                if let Some((m, c)) = inertial(child_link)? {
                    if let Some(last) = links_mass.last_mut() {
                        let c_prev = (pending * Point3::from(c)).coords;
                        let tot = last.0 + m;
                        if tot > 0.0 {
                            last.1 = (last.1 * last.0 + c_prev * m) / tot;
                        }
                        last.0 = tot;
                    }
                }
            }
            "revolute" | "continuous" | "prismatic" => {
                let axis = parse_vec(child(*j, "axis").and_then(|a| a.attribute("xyz")).or(Some("1 0 0")), file, &format!("joint '{jname}' axis"))?;
                if axis.norm() < 1e-12 {
                    return Err(bad(file, format!("joint '{jname}': zero axis")));
                }
                let ra = pose_from_parts(&z_to(&axis.normalize()), &Vector3::zeros());
                // joint frame = previous joint frame (displaced) · pending · origin · R_a
                transforms.push(pending * o * ra);
                pending = ra.inverse();
                let kind = if jtype == "prismatic" {
                    JointKind::Prismatic
                } else {
                    JointKind::Revolute
                };
                let scale = if kind == JointKind::Prismatic { 1000.0 } else { 1.0 };
                let limits = match child(*j, "limit") {
                    Some(l) if jtype != "continuous" => {
                        limit(l, file, jname, kind)?.map(|[lo, hi]| (lo * scale, hi * scale))
                    }
                    _ => None,
                };
                let jn: String = jname
                    .chars()
                    .map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' })
                    .take(32)
                    .collect();
                urdf_names.push(jname);
                out_joints.push(Joint {
                    name: jn,
                    kind,
                    actuated: true,
                    home: 0.0,
                    limits,
                });
                match inertial(child_link)? {
                    Some((m, c)) => links_mass.push((m, (pending * Point3::from(c)).coords)),
                    None => {
                        has_mass = false;
                        links_mass.push((0.0, Vector3::zeros()));
                    }
                }
            }
            other => {
                return Err(bad(
                    file,
                    format!("joint '{jname}' has type '{other}': only revolute, continuous, prismatic and fixed joints can be on the chain"),
                ))
            }
        }
    }
    if out_joints.is_empty() {
        return Err(bad(
            file,
            format!("no moving joint between '{base_link}' and '{tip_link}'"),
        ));
    }
    transforms.push(pending);
    let named: Vec<(String, &str)> = urdf_names
        .iter()
        .zip(&out_joints)
        .map(|(u, j)| {
            let field = if *u == j.name {
                format!("joint '{u}'")
            } else {
                format!("joint '{u}' (as '{}')", j.name)
            };
            (field, j.name.as_str())
        })
        .collect();
    check_command_names(&named).map_err(|e| bad(file, e.to_string()))?;
    // the <kinecal> element
    let frame = |tag: &str| -> Result<(Pose, bool)> {
        let Some(n) = kc.and_then(|k| child(k, tag)) else {
            return Ok((Pose::identity(), true));
        };
        let p = origin(Some(n), 1.0, file, &format!("<kinecal><{tag}>"))?;
        let est = match n.attribute("estimate").unwrap_or("false") {
            "true" => true,
            "false" => false,
            o => {
                return Err(bad(
                    file,
                    format!("<kinecal><{tag}> estimate='{o}': true or false"),
                ))
            }
        };
        Ok((p, est))
    };
    let (base, estimate_base) = frame("base")?;
    let (tool, estimate_tool) = frame("tool")?;
    for (what, v) in [
        ("base", base.translation.vector),
        ("tool", tool.translation.vector),
    ] {
        kinecal_block_in_mm(&[v], file, &format!("<kinecal><{what}> xyz"))?;
    }
    let pts: Vec<[f64; 3]> = kc
        .map(|k| {
            k.children()
                .filter(|c| c.has_tag_name("point"))
                .map(|c| {
                    parse_vec(c.attribute("xyz"), file, "<kinecal><point> xyz")
                        .map(|v| [v.x, v.y, v.z])
                })
                .collect::<Result<Vec<_>>>()
        })
        .transpose()?
        .unwrap_or_default();
    let pv: Vec<Vector3<f64>> = pts.iter().map(|p| Vector3::from(*p)).collect();
    kinecal_block_in_mm(&pv, file, "<kinecal><point> xyz")?;
    let kind = kc.and_then(|k| k.attribute("kind")).unwrap_or("pose");
    let (kind, points) = measurement_block(kind, &pts, "<kinecal>")?;
    let gravity = match kc.and_then(|k| k.attribute("gravity")) {
        Some(g) => parse_vec(Some(g), file, "<kinecal gravity>")?,
        None => Vector3::new(0.0, 0.0, -9.81),
    };
    SerialParts {
        name,
        joints: out_joints,
        transforms,
        links: if has_mass {
            links_mass
                .into_iter()
                .map(|(mass, com)| LinkMass { mass, com })
                .collect()
        } else {
            Vec::new()
        },
        gravity,
        base,
        tool,
        estimate_base,
        estimate_tool,
        kind,
        points,
    }
    .build()
}

#[cfg(test)]
mod tests {
    use super::*;

    const UR10: &str = include_str!("../../examples/ur10/robot.urdf");

    fn refused(text: &str) -> String {
        from_urdf(text, "r.urdf", None, None)
            .unwrap_err()
            .to_string()
    }

    /// The UR10 with the `<limit>` of joint `elbow` replaced.
    fn elbow_limit(limit: &str) -> String {
        let old = r#"<axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="330" velocity="2.09"/></joint>
  <joint name="wrist_1""#;
        assert!(UR10.contains(old));
        UR10.replace(
            old,
            &format!("<axis xyz=\"0 0 1\"/>{limit}</joint>\n  <joint name=\"wrist_1\""),
        )
    }

    /// The `<kinecal>` element is in mm: a tool or reflectors written in
    /// metres (as the joints are) are refused, not read as 0.1 mm.
    #[test]
    fn a_kinecal_element_in_metres_is_refused() {
        let tool = r#"<tool xyz="0 0 109" "#;
        assert!(UR10.contains(tool));
        let e = refused(&UR10.replace(tool, r#"<tool xyz="0 0 0.109" "#));
        assert!(e.contains("<kinecal><tool>") && e.contains("metres"), "{e}");
        let pts = UR10.replace(
            r#"kind="pose">"#,
            r#"kind="points"><point xyz="0 0 0"/><point xyz="0.1 0 0"/><point xyz="0 0.1 0"/>"#,
        );
        let e = refused(&pts);
        assert!(
            e.contains("<kinecal><point>") && e.contains("metres"),
            "{e}"
        );
    }

    #[test]
    fn bad_limits_are_refused_naming_the_joint_and_attribute() {
        // these used to leave the joint silently without limits
        for (limit, want) in [
            (r#"<limit lower="1.0" upper="-1.0"/>"#, "min < max"),
            (r#"<limit lower="-3,14" upper="3.14"/>"#, "lower=\"-3,14\""),
            (r#"<limit lower="-3.14" upper="nan"/>"#, "upper=\"nan\""),
            (r#"<limit upper="3.14"/>"#, "gives upper but not lower"),
        ] {
            let e = refused(&elbow_limit(limit));
            assert!(
                e.contains("r.urdf") && e.contains("joint 'elbow'") && e.contains(want),
                "{limit}: {e}"
            );
        }
        let m = from_urdf(&elbow_limit(r#"<limit effort="1"/>"#), "r.urdf", None, None).unwrap();
        assert!(m.limbs[0].joints[2].limits.is_none());
    }

    #[test]
    fn a_mass_that_is_not_finite_and_non_negative_is_refused() {
        for v in ["nan", "-2.0", "inf"] {
            let e = refused(&UR10.replace(
                r#"<mass value="4.27"/>"#,
                &format!(r#"<mass value="{v}"/>"#),
            ));
            assert!(e.contains("link 'link3'") && e.contains("mass"), "{v}: {e}");
        }
    }

    #[test]
    fn joint_names_are_checked_as_for_every_description() {
        // two joints of one name once sanitised, and a command column like a data column
        let e = refused(
            &UR10
                .replace(r#"name="wrist_2""#, r#"name="wrist-1""#)
                .replace(r#"name="wrist_1""#, r#"name="wrist 1""#),
        );
        assert!(
            e.contains("joint 'wrist-1' (as 'wrist_1')")
                && e.contains("joint 'wrist 1' (as 'wrist_1')"),
            "{e}"
        );
        let e = refused(&UR10.replace(r#"name="wrist_3""#, r#"name="qx""#));
        assert!(
            e.contains("joint 'qx'") && e.contains("data columns"),
            "{e}"
        );
    }

    #[test]
    fn degenerate_reflector_layouts_are_refused() {
        let pts = r#"<point xyz="0 0 0"/><point xyz="10 0 0"/><point xyz="20 0 0"/></kinecal>"#;
        let text = UR10
            .replace(r#"kind="pose""#, r#"kind="points""#)
            .replace("</kinecal>", pts);
        let e = refused(&text);
        assert!(
            e.contains("<kinecal>.points") && e.contains("one line"),
            "{e}"
        );
    }
}
