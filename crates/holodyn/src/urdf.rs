//! Building a [`Model`] from a URDF description (parsed with `urdf-rs`).
//!
//! # What is modelled
//!
//! * **The chain** is the path of joints from the root link (or
//!   [`UrdfOptions::base`]) down to the end-effector link
//!   ([`UrdfOptions::end_effector`]). The default end-effector is the unique
//!   leaf link below the base whose path contains a moving joint; when there
//!   are several such leaves (UR5: `ee_link` and `tool0`) the call fails and
//!   the message lists the candidates.
//! * **Joint kinds**: `revolute`, `continuous` (a revolute joint without
//!   limits), `prismatic` and `fixed`. A `floating`, `planar` or `spherical`
//!   joint on the path is an [`Error::Urdf`] naming the joint. A link with two
//!   parents (a closed loop, impossible in URDF's tree) is an error too, as is
//!   a file with more than one root link.
//! * **Fixed joints merge bodies.** Links joined by fixed joints form one rigid
//!   body: each link's inertia is moved into the frame of the moving joint
//!   that carries it with [`Transform::inertia_to_parent`] (R·I·Rᵀ plus the
//!   parallel-axis term), and the fixed placements are folded into the
//!   placement of the next moving joint. Links before the first moving joint
//!   belong to the fixed base: their inertia is dropped (it never moves) and
//!   their placements compose into the first joint's placement; subtrees that
//!   hang off the base are ignored, whatever their joints. Links after the
//!   last moving joint merge into the last body, and the end-effector frame
//!   is (the fixed chain from the last moving body to the end-effector link)
//!   ∘ [`UrdfOptions::tool`].
//! * **Branches off the path** that are attached by fixed joints merge
//!   automatically. A moving joint off the path (e.g. the Panda's finger
//!   joints, which hang off `panda_hand` while the end-effector is
//!   `panda_hand_tcp`) is an error that lists those joints and asks for them
//!   in [`UrdfOptions::locked_joints`] as `(name, position)`. A locked joint
//!   becomes a fixed joint at that position (its origin composed with the
//!   joint motion at q) and its subtree merges like any fixed subtree: this
//!   reproduces Pinocchio's `buildReducedModel`. A joint on the path may be
//!   locked too. `mimic` tags are ignored (each joint is independent).
//! * **Inertials**: `<inertial><origin xyz rpy/><mass/><inertia …/></inertial>`
//!   gives the tensor about the centre of mass in the inertial frame (rotated
//!   by rpy), so the link-frame inertia is
//!   `Inertia::from_com(m, xyz, R·I·Rᵀ)`. A moving body whose merged mass is
//!   zero **and** none of whose links has an `<inertial>` element is an error
//!   naming the links (never a silent zero); an explicit zero mass is fine.
//!   (urdf-rs represents a missing `<inertial>` as a zero one, so its presence
//!   is read from the XML text itself.)
//! * A missing `<origin>` is the identity; a missing `<axis>` is (1, 0, 0) as
//!   the URDF specification says; axes are normalised by [`Model::new`].
//! * **Limits**: `(lower, upper)` of `<limit>` for revolute and prismatic
//!   joints (URDF < 1.2 reads missing bounds as 0, URDF ≥ 1.2 as ∓∞, as
//!   urdf-rs does); `None` for continuous joints.
//! * Body `i` is named after the child link of the i-th moving joint; the
//!   model takes the robot's name and the end-effector link's name.
//!
//! # Errors
//!
//! An unreadable file is [`Error::File`]; malformed XML is [`Error::Urdf`]
//! with urdf-rs's message (the path of a string is shown as `<string>`);
//! an unknown end-effector, base or locked-joint name is
//! [`Error::UnknownName`] with the known names.

use std::collections::{HashMap, HashSet};

use urdf_rs::JointType;

use crate::error::{Error, Result};
use crate::model::{Body, JointKind, Model};
use crate::spatial::{rot_axis, Inertia, Mat3, Transform, Vec3};

/// Options of [`from_urdf_file`] and [`from_urdf_str`].
#[derive(Clone, Debug, PartialEq)]
pub struct UrdfOptions {
    /// End-effector link; `None` picks the unique moving leaf link.
    pub end_effector: Option<String>,
    /// Base link (treated as fixed to the world); `None` is the root link.
    pub base: Option<String>,
    /// Joints to lock, with their positions (rad or m); they become fixed.
    pub locked_joints: Vec<(String, f64)>,
    /// Tool frame in the end-effector link's frame (identity by default).
    pub tool: Transform,
    /// Gravity in the base frame (default `[0, 0, −9.81]` m/s²).
    pub gravity: Vec3,
}

impl Default for UrdfOptions {
    fn default() -> Self {
        UrdfOptions {
            end_effector: None,
            base: None,
            locked_joints: Vec::new(),
            tool: Transform::IDENTITY,
            gravity: Vec3::new(0.0, 0.0, -9.81),
        }
    }
}

/// Reads the URDF file at `path` and builds the serial chain described in the
/// [module docs](self).
pub fn from_urdf_file(path: &str, opts: &UrdfOptions) -> Result<Model> {
    let xml = std::fs::read_to_string(path).map_err(|e| Error::File {
        path: path.to_string(),
        reason: e.to_string(),
    })?;
    build(&xml, path, opts)
}

/// Builds the serial chain described in the [module docs](self) from URDF
/// text; errors show the path as `<string>`.
pub fn from_urdf_str(xml: &str, opts: &UrdfOptions) -> Result<Model> {
    build(xml, "<string>", opts)
}

/// The joint types the chain can contain.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Fixed,
    Moving(JointKind, bool),
    Unsupported(&'static str),
}

fn kind_of(t: &JointType) -> Kind {
    match t {
        JointType::Revolute => Kind::Moving(JointKind::Revolute, true),
        JointType::Continuous => Kind::Moving(JointKind::Revolute, false),
        JointType::Prismatic => Kind::Moving(JointKind::Prismatic, true),
        JointType::Fixed => Kind::Fixed,
        JointType::Floating => Kind::Unsupported("floating"),
        JointType::Planar => Kind::Unsupported("planar"),
        JointType::Spherical => Kind::Unsupported("spherical"),
    }
}

fn pose(p: &urdf_rs::Pose) -> Transform {
    Transform::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn axis_of(j: &urdf_rs::Joint) -> Vec3 {
    Vec3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2])
}

fn join(names: impl IntoIterator<Item = impl AsRef<str>>) -> String {
    let v: Vec<String> = names.into_iter().map(|s| s.as_ref().to_string()).collect();
    if v.is_empty() {
        "(none)".into()
    } else {
        v.join(", ")
    }
}

/// Link-frame inertia of a URDF `<inertial>`.
fn link_inertia(l: &urdf_rs::Link) -> Inertia {
    let i = &l.inertial.inertia;
    let t = pose(&l.inertial.origin);
    let i_c = Mat3::new(i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz);
    Inertia::from_com(l.inertial.mass.value, t.pos, t.rot * i_c * t.rot.transpose())
}

struct Tree<'a> {
    robot: &'a urdf_rs::Robot,
    link_index: HashMap<&'a str, usize>,
    /// Joint index whose child is the link, per link.
    parent_joint: Vec<Option<usize>>,
    /// Joint indices whose parent is the link, per link (file order).
    child_joints: Vec<Vec<usize>>,
}

struct Builder<'a> {
    tree: Tree<'a>,
    path: &'a str,
    locked: HashMap<&'a str, f64>,
    with_inertial: HashSet<String>,
}

impl<'a> Builder<'a> {
    fn urdf_err(&self, reason: String) -> Error {
        Error::Urdf {
            path: self.path.to_string(),
            reason,
        }
    }

    fn joint(&self, j: usize) -> &'a urdf_rs::Joint {
        &self.tree.robot.joints[j]
    }

    fn link_name(&self, l: usize) -> &'a str {
        &self.tree.robot.links[l].name
    }

    fn child_link(&self, j: usize) -> usize {
        self.tree.link_index[self.joint(j).child.link.as_str()]
    }

    /// True when the joint moves in the model (moving and not locked).
    fn is_free(&self, j: usize) -> bool {
        let jt = self.joint(j);
        matches!(kind_of(&jt.joint_type), Kind::Moving(..)) && !self.locked.contains_key(jt.name.as_str())
    }

    /// Placement of the joint's child link in its parent link for a rigid
    /// (fixed or locked) joint.
    fn rigid_placement(&self, j: usize) -> Transform {
        let jt = self.joint(j);
        let origin = pose(&jt.origin);
        match (kind_of(&jt.joint_type), self.locked.get(jt.name.as_str())) {
            (Kind::Moving(kind, _), Some(&q)) => {
                let a = axis_of(jt);
                let a = a / a.norm();
                let motion = match kind {
                    JointKind::Revolute => Transform::new(rot_axis(&a, q), Vec3::zeros()),
                    JointKind::Prismatic => Transform::new(Mat3::identity(), a * q),
                };
                origin.compose(&motion)
            }
            _ => origin,
        }
    }

    /// Moving joints (not locked) on the way from `base` to `link`, and all joints on it.
    fn path_to(&self, base: usize, link: usize) -> Option<Vec<usize>> {
        let mut joints = Vec::new();
        let mut l = link;
        while l != base {
            let j = self.tree.parent_joint[l]?;
            joints.push(j);
            l = self.tree.link_index[self.joint(j).parent.link.as_str()];
        }
        joints.reverse();
        Some(joints)
    }

    /// Leaves below `base` whose path has at least one free joint.
    fn moving_leaves(&self, base: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = vec![(base, false)];
        while let Some((l, moved)) = stack.pop() {
            let children = &self.tree.child_joints[l];
            if children.is_empty() && moved {
                out.push(l);
            }
            for &j in children.iter().rev() {
                stack.push((self.child_link(j), moved || self.is_free(j)));
            }
        }
        out
    }
}

/// Links of one rigid body found by walking from its root link through rigid
/// joints, stopping at `next` (the next joint of the chain).
struct RigidSet {
    /// (link index, link frame in the body frame)
    links: Vec<(usize, Transform)>,
}

fn build(xml: &str, path: &str, opts: &UrdfOptions) -> Result<Model> {
    let robot = urdf_rs::read_from_string(xml).map_err(|e| Error::Urdf {
        path: path.to_string(),
        reason: e.to_string(),
    })?;
    let urdf_err = |reason: String| Error::Urdf {
        path: path.to_string(),
        reason,
    };

    // ---- the tree
    let mut link_index = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.as_str(), i).is_some() {
            return Err(urdf_err(format!("link '{}' is defined twice", l.name)));
        }
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut joint_names = HashSet::new();
    for (j, jt) in robot.joints.iter().enumerate() {
        if !joint_names.insert(jt.name.as_str()) {
            return Err(urdf_err(format!("joint '{}' is defined twice", jt.name)));
        }
        let p = *link_index.get(jt.parent.link.as_str()).ok_or_else(|| {
            urdf_err(format!(
                "joint '{}': parent link '{}' is not defined",
                jt.name, jt.parent.link
            ))
        })?;
        let c = *link_index.get(jt.child.link.as_str()).ok_or_else(|| {
            urdf_err(format!(
                "joint '{}': child link '{}' is not defined",
                jt.name, jt.child.link
            ))
        })?;
        if let Some(other) = parent_joint[c] {
            return Err(urdf_err(format!(
                "link '{}' has two parent joints ('{}' and '{}'): closed loops are not allowed in URDF's tree",
                jt.child.link, robot.joints[other].name, jt.name
            )));
        }
        parent_joint[c] = Some(j);
        child_joints[p].push(j);
    }
    let roots: Vec<usize> = (0..robot.links.len()).filter(|&l| parent_joint[l].is_none()).collect();
    if roots.len() != 1 {
        return Err(urdf_err(format!(
            "a URDF needs exactly one root link, found {}: [{}]",
            roots.len(),
            join(roots.iter().map(|&l| robot.links[l].name.as_str()))
        )));
    }
    // a root exists and every other link has one parent, so there is no cycle
    let all_links = || join(robot.links.iter().map(|l| l.name.as_str()));
    let all_joints = || join(robot.joints.iter().map(|j| j.name.as_str()));

    // ---- options
    let mut locked = HashMap::new();
    for (name, q) in &opts.locked_joints {
        let Some(jt) = robot.joints.iter().find(|j| &j.name == name) else {
            return Err(Error::UnknownName {
                what: "locked joint".into(),
                name: name.clone(),
                known: all_joints(),
            });
        };
        if !matches!(kind_of(&jt.joint_type), Kind::Moving(..)) {
            return Err(Error::Invalid(format!(
                "locked joint '{name}' is {:?}; only revolute, continuous and prismatic joints can be locked",
                jt.joint_type
            )));
        }
        if !q.is_finite() {
            return Err(Error::Invalid(format!(
                "locked joint '{name}': position {q} is not finite"
            )));
        }
        if axis_of(jt).norm() < 1e-12 {
            return Err(urdf_err(format!("joint '{name}': axis has zero length")));
        }
        if locked.insert(name.as_str(), *q).is_some() {
            return Err(Error::Invalid(format!("joint '{name}' is locked twice")));
        }
    }
    let find_link = |name: &String, what: &str| {
        link_index
            .get(name.as_str())
            .copied()
            .ok_or_else(|| Error::UnknownName {
                what: what.into(),
                name: name.clone(),
                known: all_links(),
            })
    };
    let base = match &opts.base {
        Some(b) => find_link(b, "base link")?,
        None => roots[0],
    };
    let b = Builder {
        tree: Tree {
            robot: &robot,
            link_index: link_index.clone(),
            parent_joint,
            child_joints,
        },
        path,
        locked,
        with_inertial: links_with_inertial(xml),
    };
    let ee = match &opts.end_effector {
        Some(e) => find_link(e, "end-effector link")?,
        None => {
            let leaves = b.moving_leaves(base);
            if leaves.len() != 1 {
                return Err(b.urdf_err(format!(
                    "cannot choose the end-effector: {} leaf links below '{}' move ([{}]); pass end_effector",
                    leaves.len(),
                    b.link_name(base),
                    join(leaves.iter().map(|&l| b.link_name(l)))
                )));
            }
            leaves[0]
        }
    };
    let chain = b.path_to(base, ee).ok_or_else(|| {
        b.urdf_err(format!(
            "end-effector link '{}' is not below the base link '{}'",
            b.link_name(ee),
            b.link_name(base)
        ))
    })?;
    for &j in &chain {
        if let Kind::Unsupported(k) = kind_of(&b.joint(j).joint_type) {
            return Err(b.urdf_err(format!(
                "joint '{}' on the path from '{}' to '{}' is {k}; holodyn models revolute, continuous, \
                 prismatic and fixed joints only",
                b.joint(j).name,
                b.link_name(base),
                b.link_name(ee)
            )));
        }
    }
    let free: Vec<usize> = chain.iter().copied().filter(|&j| b.is_free(j)).collect();
    if free.is_empty() {
        return Err(b.urdf_err(format!(
            "no moving joint between the base '{}' and the end-effector '{}'",
            b.link_name(base),
            b.link_name(ee)
        )));
    }
    let on_chain: HashSet<usize> = chain.iter().copied().collect();

    // ---- the base: placement of the first free joint's parent link in the base frame
    let mut to_first = Transform::IDENTITY;
    for &j in chain.iter().take_while(|&&j| j != free[0]) {
        to_first = to_first.compose(&b.rigid_placement(j));
    }

    // ---- the moving bodies
    let mut bodies = Vec::with_capacity(free.len());
    let mut off_path_moving: Vec<String> = Vec::new();
    let mut off_path_unsupported: Vec<String> = Vec::new();
    let mut placement = to_first.compose(&pose(&b.joint(free[0]).origin));
    let mut ee_in_last = Transform::IDENTITY;
    let mut massless: Option<Error> = None;
    for (i, &j) in free.iter().enumerate() {
        let next = free.get(i + 1).copied();
        let root = b.child_link(j);
        // walk the rigid set
        let mut set = RigidSet { links: Vec::new() };
        let mut stack = vec![(root, Transform::IDENTITY)];
        while let Some((l, t)) = stack.pop() {
            set.links.push((l, t));
            for &c in b.tree.child_joints[l].iter().rev() {
                if Some(c) == next {
                    continue;
                }
                let cj = b.joint(c);
                match kind_of(&cj.joint_type) {
                    Kind::Unsupported(k) => off_path_unsupported.push(format!("{} ({k})", cj.name)),
                    Kind::Moving(..) if b.is_free(c) => {
                        if !on_chain.contains(&c) {
                            off_path_moving.push(cj.name.clone());
                        }
                    }
                    _ => stack.push((b.child_link(c), t.compose(&b.rigid_placement(c)))),
                }
            }
        }
        let mut inertia = Inertia::ZERO;
        let mut any_inertial = false;
        for &(l, t) in &set.links {
            let link = &robot.links[l];
            if link.inertial.mass.value < 0.0 || !link.inertial.mass.value.is_finite() {
                return Err(b.urdf_err(format!(
                    "link '{}': mass {} must be finite and >= 0",
                    link.name, link.inertial.mass.value
                )));
            }
            any_inertial |= b.with_inertial.contains(&link.name);
            inertia += t.inertia_to_parent(&link_inertia(link));
        }
        let jt = b.joint(j);
        if inertia.mass == 0.0 && !any_inertial && massless.is_none() {
            massless = Some(b.urdf_err(format!(
                "link{} [{}] moved by joint '{}' {} no <inertial>: the body would be massless; \
                 give it an <inertial> (an explicit zero mass is allowed)",
                if set.links.len() > 1 { "s" } else { "" },
                join(set.links.iter().map(|&(l, _)| b.link_name(l))),
                jt.name,
                if set.links.len() > 1 { "have" } else { "has" },
            )));
        }
        let find = |link: usize| set.links.iter().find(|&&(l, _)| l == link).map(|&(_, t)| t);
        let (kind, limited) = match kind_of(&jt.joint_type) {
            Kind::Moving(k, lim) => (k, lim),
            _ => unreachable!("free joints are moving"),
        };
        bodies.push(Body {
            name: b.link_name(root).to_string(),
            joint_name: jt.name.clone(),
            kind,
            axis: axis_of(jt),
            placement,
            inertia,
            limits: limited.then_some((jt.limit.lower, jt.limit.upper)),
        });
        match next {
            Some(nj) => {
                let parent = b.tree.link_index[b.joint(nj).parent.link.as_str()];
                let t = find(parent).expect("the next chain joint hangs off this rigid body");
                placement = t.compose(&pose(&b.joint(nj).origin));
            }
            None => ee_in_last = find(ee).expect("the end-effector is rigidly attached to the last body"),
        }
    }
    if !off_path_unsupported.is_empty() {
        return Err(b.urdf_err(format!(
            "joints [{}] hang off the chain and cannot be merged or locked",
            join(&off_path_unsupported)
        )));
    }
    if !off_path_moving.is_empty() {
        return Err(b.urdf_err(format!(
            "joints [{}] move but are not on the path from '{}' to '{}'; pass them in locked_joints as \
             (name, position) to lock them",
            join(&off_path_moving),
            b.link_name(base),
            b.link_name(ee)
        )));
    }
    if let Some(e) = massless {
        return Err(e);
    }
    Model::new(
        robot.name.clone(),
        bodies,
        opts.gravity,
        b.link_name(ee),
        ee_in_last.compose(&opts.tool),
    )
}

/// Names of the links that have an `<inertial>` child, read from the XML
/// text (urdf-rs turns a missing `<inertial>` into a zero one). Only `<link>`
/// elements directly under the root element count; comments, CDATA,
/// processing instructions and declarations are skipped.
fn links_with_inertial(xml: &str) -> HashSet<String> {
    let mut out = HashSet::new();
    let s = xml.as_bytes();
    let mut i = 0;
    let mut depth = 0usize;
    let mut current: Option<String> = None;
    let skip_to = |from: usize, end: &str| xml[from..].find(end).map(|k| from + k + end.len()).unwrap_or(s.len());
    while i < s.len() {
        if s[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &xml[i..];
        if rest.starts_with("<!--") {
            i = skip_to(i + 4, "-->");
        } else if rest.starts_with("<![CDATA[") {
            i = skip_to(i + 9, "]]>");
        } else if rest.starts_with("<?") {
            i = skip_to(i + 2, "?>");
        } else if rest.starts_with("<!") {
            i = skip_to(i + 2, ">");
        } else if rest.starts_with("</") {
            let end = skip_to(i + 2, ">");
            let name = xml[i + 2..end - 1].trim();
            depth = depth.saturating_sub(1);
            if depth == 1 && name == "link" {
                current = None;
            }
            i = end;
        } else {
            // a start tag: find its end, respecting quoted attribute values
            let mut k = i + 1;
            let mut quote: Option<u8> = None;
            while k < s.len() {
                match (quote, s[k]) {
                    (None, b'"') | (None, b'\'') => quote = Some(s[k]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                k += 1;
            }
            let tag = &xml[i + 1..k.min(s.len())];
            let self_closing = tag.ends_with('/');
            let name_end = tag.find(|c: char| c.is_whitespace() || c == '/').unwrap_or(tag.len());
            let name = &tag[..name_end];
            if depth == 1 && name == "link" {
                current = attribute(tag, "name");
            } else if depth == 2 && name == "inertial" {
                if let Some(l) = &current {
                    out.insert(l.clone());
                }
            }
            if !self_closing {
                depth += 1;
            } else if depth == 1 && name == "link" {
                current = None;
            }
            i = k + 1;
        }
    }
    out
}

/// The value of attribute `name` in the text of a start tag.
fn attribute(tag: &str, name: &str) -> Option<String> {
    let mut rest = tag;
    while let Some(k) = rest.find(name) {
        let before_ok = k > 0 && rest[..k].ends_with(|c: char| c.is_whitespace());
        let after = rest[k + name.len()..].trim_start();
        if before_ok {
            if let Some(after) = after.strip_prefix('=') {
                let after = after.trim_start();
                let q = after.chars().next()?;
                if q == '"' || q == '\'' {
                    let end = after[1..].find(q)?;
                    return Some(unescape(&after[1..1 + end]));
                }
            }
        }
        rest = &rest[k + name.len()..];
    }
    None
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inertial_presence_scanner() {
        let xml = r#"<?xml version="1.0"?>
<!-- <link name="commented"><inertial/></link> -->
<robot name="r">
  <link name='a'><visual><inertial/></visual></link>
  <link name="b" />
  <link name="c"><inertial><mass value="0"/></inertial></link>
  <gazebo reference="a"><link name="d"><inertial/></link></gazebo>
  <link name="e&amp;f">
    <inertial><mass value="1"/></inertial>
  </link>
</robot>"#;
        let s = links_with_inertial(xml);
        let mut v: Vec<_> = s.into_iter().collect();
        v.sort();
        assert_eq!(v, vec!["c".to_string(), "e&f".to_string()]);
    }
}
