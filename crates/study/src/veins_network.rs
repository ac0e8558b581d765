//! `[veins]` as a network: `[[veins.junctions]]` and `[[veins.sinuses]]` by name, the lines'
//! `from` and `to` joining their ends to them, checked as a whole (docs/model.md section 9):
//! every name known, every node joined, no line end joined twice, every node drained by a line
//! leaving it, no loop, and the measured line draining out of the network.
//!
//! Defaults, where a key is left out: a sinus' exponents are the tube law's (n1 = 10, n2 =
//! 1.5: a compartment that distends stiffly and collapses softly, as a vein does).

use crate::context::{Bound, Ctx};
use crate::error::InputError;
use crate::schema::*;
use cuffsim_tissue::venous::{VeinLine, VeinNode};
use cuffsim_veins::{End, Joint, NodeKind, SinusLaw};
use std::ops::Range;

/// The name no line may take: the network's own figures' prefix in sweeps and optimisations.
pub const NETWORK_FIGURES: &str = "clinical";

/// The nodes, joints and measured line of `v` over its resolved `lines`.
pub(crate) fn resolve_network(
    cx: &Ctx<'_>,
    v: &VeinsSection,
    lines: &[VeinLine],
) -> Result<(Vec<VeinNode>, Vec<Joint>, usize), InputError> {
    let mut nodes: Vec<(VeinNode, Range<usize>)> = Vec::new();
    // Each node's resistance to the lines leaving it (Pa s/m^3).
    let mut outlet_resistance = Vec::new();
    for j in &v.junctions {
        let name = node_name(cx, &j.name, "veins.junctions.name", &nodes, lines)?;
        let node = VeinNode {
            name,
            kind: NodeKind::Junction,
            point_m: None,
            bladder: None,
            outside_tissue: false,
        };
        nodes.push((node, j.name.span()));
        outlet_resistance.push(0.0);
    }
    for s in &v.sinuses {
        let name = node_name(cx, &s.name, "veins.sinuses.name", &nodes, lines)?;
        nodes.push((sinus(cx, s, name)?, s.name.span()));
        outlet_resistance.push(cx.opt(
            &s.outlet_resistance,
            "veins.sinuses.outlet_resistance",
            Bound::NonNegative,
            0.0,
        )?);
    }
    let mut joints = Vec::new();
    for (l, input) in v.lines.iter().enumerate() {
        for (end, given) in [(End::Distal, &input.from), (End::Proximal, &input.to)] {
            let Some(given) = given else { continue };
            let key = match end {
                End::Distal => "veins.lines.from",
                End::Proximal => "veins.lines.to",
            };
            let name = given.get_ref().trim();
            let Some(node) = nodes.iter().position(|(n, _)| n.name == name) else {
                return Err(cx.err(
                    given.span(),
                    key,
                    format!(
                        "line `{}` names `{name}`, which is no [[veins.junctions]] or [[veins.sinuses]] name",
                        lines[l].name
                    ),
                ));
            };
            refuse_own_end(cx, input, end)?;
            joints.push(Joint {
                line: l,
                end,
                node,
                resistance_pa_s_m3: match end {
                    End::Distal => outlet_resistance[node],
                    End::Proximal => 0.0,
                },
            });
        }
    }
    check_nodes(cx, &nodes, &joints, lines)?;
    check_no_loop(cx, v, &nodes, &joints, lines)?;
    let measured = measured_line(cx, v, &joints, lines)?;
    Ok((
        nodes.into_iter().map(|(n, _)| n).collect(),
        joints,
        measured,
    ))
}

/// A node's name, checked: a plain name, not a line's or another node's.
fn node_name(
    cx: &Ctx<'_>,
    name: &Sp<String>,
    key: &str,
    nodes: &[(VeinNode, Range<usize>)],
    lines: &[VeinLine],
) -> Result<String, InputError> {
    let n = name.get_ref().trim().to_string();
    if n.is_empty() || n.contains([',', '"', '\n', '.']) {
        return Err(cx.err(
            name.span(),
            key,
            "a name of letters, digits, spaces, - or _",
        ));
    }
    if nodes.iter().any(|(k, _)| k.name == n) || lines.iter().any(|l| l.name == n) {
        return Err(cx.err(
            name.span(),
            key,
            format!("`{n}` names a line, junction or sinus already"),
        ));
    }
    Ok(n)
}

/// One `[[veins.sinuses]]`: its law, and its centre or the bladder pressing it.
fn sinus(cx: &Ctx<'_>, s: &VeinSinusInput, name: String) -> Result<VeinNode, InputError> {
    let (point_m, bladder) = pressed_by(cx, s, &name)?;
    let law = SinusLaw {
        volume0_m3: cx.check(&s.volume, "veins.sinuses.volume", Bound::Positive)?,
        stiffness_pa: cx.check(
            &s.wall_stiffness,
            "veins.sinuses.wall_stiffness",
            Bound::Positive,
        )?,
        n1: cx.opt(
            &s.distension_exponent,
            "veins.sinuses.distension_exponent",
            Bound::Positive,
            10.0,
        )?,
        n2: cx.opt(
            &s.collapse_exponent,
            "veins.sinuses.collapse_exponent",
            Bound::Positive,
            1.5,
        )?,
    };
    Ok(VeinNode {
        name,
        kind: NodeKind::Sinus(law),
        point_m,
        bladder,
        outside_tissue: s.outside_tissue.as_ref().is_some_and(|o| *o.get_ref()),
    })
}

/// Where sinus `name`'s external pressure comes from: the tissue at its centre (`point`) or a
/// bladder's contact pressure (`bladder`, stored 0-based), exactly one of them; or nowhere, for
/// a sinus `outside_tissue`, which takes neither.
fn pressed_by(
    cx: &Ctx<'_>,
    s: &VeinSinusInput,
    name: &str,
) -> Result<(Option<[f64; 3]>, Option<usize>), InputError> {
    if s.outside_tissue.as_ref().is_some_and(|o| *o.get_ref()) {
        let (key, given) = match (&s.point, &s.bladder) {
            (Some(p), _) => ("veins.sinuses.point", p.span()),
            (None, Some(b)) => ("veins.sinuses.bladder", b.span()),
            (None, None) => return Ok((None, None)),
        };
        return Err(cx.err(
            given,
            key,
            format!(
                "sinus `{name}` is `outside_tissue`, so nothing presses it: drop its `point` \
                 and `bladder`"
            ),
        ));
    }
    match (&s.point, &s.bladder) {
        (Some(point), None) => {
            let p = point.get_ref();
            if p.len() != 3 {
                return Err(cx.err(
                    point.span(),
                    "veins.sinuses.point",
                    format!("{} lengths: expected (x, y, z)", p.len()),
                ));
            }
            Ok((Some([p[0].si, p[1].si, p[2].si]), None))
        }
        (None, Some(b)) => {
            let k = *b.get_ref();
            if k < 1 || k > cx.n as i64 {
                return Err(cx.err(
                    b.span(),
                    "veins.sinuses.bladder",
                    format!(
                        "bladder {k} is not one of the study's {} (numbered from 1)",
                        cx.n
                    ),
                ));
            }
            Ok((None, Some(k as usize - 1)))
        }
        (Some(point), Some(_)) => Err(cx.err(
            point.span(),
            "veins.sinuses.point",
            format!(
                "sinus `{name}` takes the tissue's pressure at a `point` or a `bladder`'s \
                 contact pressure, not both"
            ),
        )),
        (None, None) => Err(cx.err(
            s.name.span(),
            "veins.sinuses.point",
            format!(
                "sinus `{name}` needs a `point` in the tissue, or the `bladder` that presses it \
                 (or `outside_tissue = true` for a sinus beyond the modelled tissue)"
            ),
        )),
    }
}

/// A line end joined to a node takes its pressure from the node: its own inlet (outlet) keys
/// would be ignored, so they are refused.
fn refuse_own_end(cx: &Ctx<'_>, line: &VeinLineInput, end: End) -> Result<(), InputError> {
    fn span<D>(q: &Option<SpQ<D>>) -> Option<Range<usize>> {
        q.as_ref().map(|q| q.span())
    }
    let (keys, why) = match end {
        End::Distal => (
            [
                ("inlet_pressure", span(&line.inlet_pressure)),
                ("inlet_resistance", span(&line.inlet_resistance)),
            ],
            "this line's distal end is joined to its `from` node, which sets its pressure: remove the inlet key or `from`",
        ),
        End::Proximal => (
            [
                ("outlet_pressure", span(&line.outlet_pressure)),
                ("outlet_resistance", span(&line.outlet_resistance)),
            ],
            "this line's proximal end is joined to its `to` node, which sets its pressure: remove the outlet key or `to`",
        ),
    };
    cx.refuse_given("veins.lines", &keys, why)
}

/// Every node joined, a junction by two ends at least, and each drained by a line leaving it
/// (a sinus or junction with no way out would fill without bound).
fn check_nodes(
    cx: &Ctx<'_>,
    nodes: &[(VeinNode, Range<usize>)],
    joints: &[Joint],
    lines: &[VeinLine],
) -> Result<(), InputError> {
    for (k, (node, span)) in nodes.iter().enumerate() {
        let (table, what) = match node.kind {
            NodeKind::Junction => ("veins.junctions.name", "junction"),
            NodeKind::Sinus(_) => ("veins.sinuses.name", "sinus"),
        };
        let here: Vec<&Joint> = joints.iter().filter(|j| j.node == k).collect();
        if here.is_empty() {
            return Err(cx.err(
                span.clone(),
                table,
                format!(
                    "{what} `{}` joins no line: give a line `from` or `to` it, or remove it",
                    node.name
                ),
            ));
        }
        if matches!(node.kind, NodeKind::Junction) && here.len() < 2 {
            return Err(cx.err(
                span.clone(),
                table,
                format!(
                    "junction `{}` joins one line end only (line `{}`): a junction joins two or more",
                    node.name, lines[here[0].line].name
                ),
            ));
        }
        if !here.iter().any(|j| j.end == End::Distal) {
            return Err(cx.err(
                span.clone(),
                table,
                format!(
                    "{what} `{}` has no outlet: no line starts `from` it, so the blood that enters it cannot leave",
                    node.name
                ),
            ));
        }
    }
    Ok(())
}

/// No loop: following lines from node to node in their direction of flow never comes back.
fn check_no_loop(
    cx: &Ctx<'_>,
    v: &VeinsSection,
    nodes: &[(VeinNode, Range<usize>)],
    joints: &[Joint],
    lines: &[VeinLine],
) -> Result<(), InputError> {
    // Each line joined at both ends is an edge from its `from` node to its `to` node.
    let node_at = |l: usize, end: End| {
        (joints.iter())
            .find(|j| j.line == l && j.end == end)
            .map(|j| j.node)
    };
    let edges: Vec<(usize, usize, usize)> = (0..lines.len())
        .filter_map(|l| Some((l, node_at(l, End::Distal)?, node_at(l, End::Proximal)?)))
        .collect();
    // Kahn's order: a node is removed once every edge into it is; what is left lies on a loop.
    let mut into = vec![0usize; nodes.len()];
    for &(_, _, b) in &edges {
        into[b] += 1;
    }
    let mut ready: Vec<usize> = (0..nodes.len()).filter(|&k| into[k] == 0).collect();
    let mut removed = vec![false; nodes.len()];
    while let Some(k) = ready.pop() {
        removed[k] = true;
        for &(_, a, b) in &edges {
            if a == k {
                into[b] -= 1;
                if into[b] == 0 {
                    ready.push(b);
                }
            }
        }
    }
    let Some(&(l, _, _)) = edges.iter().find(|&&(_, a, b)| !removed[a] && !removed[b]) else {
        return Ok(());
    };
    let looped: Vec<&str> = (edges.iter())
        .filter(|&&(_, a, b)| !removed[a] && !removed[b])
        .map(|&(l, _, _)| lines[l].name.as_str())
        .collect();
    let span = v.lines[l].to.as_ref().map_or(0..0, |t| t.span());
    Err(cx.err(
        span,
        "veins.lines.to",
        format!(
            "the lines {} form a loop: blood flows from the distal to the proximal end of each, so following them must lead out of the network",
            looped.join(", ")
        ),
    ))
}

/// `measured_line`, or the first line whose proximal end is free; it must drain out.
fn measured_line(
    cx: &Ctx<'_>,
    v: &VeinsSection,
    joints: &[Joint],
    lines: &[VeinLine],
) -> Result<usize, InputError> {
    let free = |l: usize| !(joints.iter()).any(|j| j.line == l && j.end == End::Proximal);
    let Some(first_free) = (0..lines.len()).find(|&l| free(l)) else {
        return Err(cx.err(
            v.lines.first().map_or(0..0, |l| l.name.span()),
            "veins.lines.to",
            "every line drains into a node: one line at least must leave the network (no `to`) for the central veins",
        ));
    };
    let Some(given) = &v.measured_line else {
        return Ok(first_free);
    };
    let name = given.get_ref().trim();
    match lines.iter().position(|l| l.name == name) {
        Some(l) if free(l) => Ok(l),
        Some(_) => Err(cx.err(
            given.span(),
            "veins.measured_line",
            format!("line `{name}` drains into a node: the measured line must leave the network (no `to`), where the blood goes to the central veins"),
        )),
        None => Err(cx.err(
            given.span(),
            "veins.measured_line",
            format!("no [[veins.lines]] is named `{name}`"),
        )),
    }
}
