//! A 3MF model part's XML, read as a stream: its unit, its objects (a mesh's vertices and
//! triangles, or components placing other objects, also in other parts through the production
//! extension's `p:path`) and its build items. Every error names the part, the line and byte, and
//! the object and triangle where one is meant.

use std::borrow::Cow;
use std::io::{BufRead, BufReader, Read};

use quick_xml::events::{BytesStart, Event};
use quick_xml::name::{Namespace, QName, ResolveResult};
use rustc_hash::FxHashMap;

use super::{Archive, find, unpack};
use crate::mesh::read::{DeclaredUnit, MAX_TEXT_TRIANGLES, integer, number, show};

/// The 3MF core namespace.
const CORE: &str = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02";
/// The production extension's namespace (`p:path`).
const PRODUCTION: &str = "http://schemas.microsoft.com/3dmanufacturing/production/2015/06";
/// Extensions a file may require that change nothing buoyant reads (colours, materials,
/// production UUIDs and paths, triangle sets).
const HARMLESS: [&str; 3] = [
    PRODUCTION,
    "http://schemas.microsoft.com/3dmanufacturing/material/2015/02",
    "http://schemas.microsoft.com/3dmanufacturing/trianglesets/2021/07",
];
/// Deepest XML nesting read; a 3MF nests six deep.
const MAX_DEPTH: usize = 64;
/// Longest run of bytes without a `<` or `>` (one tag, or text between tags).
const MAX_RUN: usize = 1 << 20;
/// Most model parts one package may spread its objects over.
const MAX_PARTS: usize = 256;

/// What a part says about its objects and build.
pub(super) struct Part {
    /// The part's name in the package.
    pub name: String,
    pub unit: DeclaredUnit,
    /// The objects, by id.
    pub objects: FxHashMap<u64, Object>,
    /// The build items (read from the root part only).
    pub items: Vec<Ref>,
}

/// An object resource.
pub(super) struct Object {
    pub name: Option<String>,
    /// Its `type` attribute ("model" when absent).
    pub kind: String,
    pub vertices: Vec<[f64; 3]>,
    /// Triangles with three different vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Triangles that repeat a vertex index (dropped, counted on every placement).
    pub repeated: usize,
    pub components: Vec<Ref>,
}

/// A placement of an object: a component's or a build item's.
pub(super) struct Ref {
    /// The part holding the object: its index in the parts read.
    pub part: usize,
    pub id: u64,
    /// The transform's 12 numbers (m00 m01 m02 ... m30 m31 m32), identity when absent.
    pub transform: [f64; 12],
    /// Where it is written, for messages ("line 12").
    pub at: String,
}

/// The identity transform.
const IDENTITY: [f64; 12] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// Read the root part `root` and every part its components name, using up `budget` (of
/// `max_bytes`).
pub(super) fn read_parts(
    zip: &mut Archive,
    names: &[String],
    root: &str,
    budget: &mut u64,
    max_bytes: u64,
) -> std::result::Result<Vec<Part>, String> {
    let mut paths = vec![root.trim_start_matches('/').to_string()];
    let mut parts = Vec::new();
    let mut counts = Counts::default();
    while parts.len() < paths.len() {
        let name = paths[parts.len()].clone();
        let i = find(names, &name).ok_or_else(|| {
            format!(
                "a component names the model part {}, which the package does not hold: export \
                 the 3MF again",
                show(name.as_bytes())
            )
        })?;
        let r = unpack(zip, i, &name, budget, max_bytes)?;
        let mut p = Parser::new(
            BufReader::with_capacity(1 << 16, r),
            &name,
            parts.is_empty(),
        );
        let part = p
            .run(&mut paths, &mut counts)
            .map_err(|m| format!("3MF part {}, {}: {m}", show(name.as_bytes()), p.at()))?;
        if paths.len() > MAX_PARTS {
            return Err(format!(
                "its components spread over more than {MAX_PARTS} model parts"
            ));
        }
        parts.push(part);
    }
    Ok(parts)
}

/// Vertices and triangles stored over all parts, bounded by [`MAX_TEXT_TRIANGLES`] each.
#[derive(Default)]
struct Counts {
    vertices: usize,
    triangles: usize,
}

/// Where the parser is, by the core elements around it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tag {
    Model,
    Resources,
    Object,
    Mesh,
    Vertices,
    Triangles,
    Components,
    Build,
    /// Anything else (metadata, extensions): skipped with what it holds.
    Other,
}

/// A part's XML reader and what it has read so far.
struct Parser<R: BufRead> {
    xml: quick_xml::NsReader<Counted<R>>,
    root: bool,
    stack: Vec<Tag>,
    part: Part,
    object: Option<(u64, Object)>,
}

impl<R: BufRead> Parser<R> {
    fn new(r: R, name: &str, root: bool) -> Self {
        let mut xml = quick_xml::NsReader::from_reader(Counted {
            r,
            lines: 0,
            run: 0,
        });
        xml.config_mut().check_end_names = true;
        Parser {
            xml,
            root,
            stack: Vec::new(),
            part: Part {
                name: name.to_string(),
                unit: DeclaredUnit {
                    name: "millimeter",
                    mm: 1.0,
                },
                objects: FxHashMap::default(),
                items: Vec::new(),
            },
            object: None,
        }
    }

    /// Where the reader is: "line L (byte B)".
    fn at(&self) -> String {
        format!(
            "line {} (byte {})",
            self.xml.get_ref().lines + 1,
            self.xml.buffer_position()
        )
    }

    /// Read the whole part; part names its components refer to are added to `paths`.
    fn run(
        &mut self,
        paths: &mut Vec<String>,
        counts: &mut Counts,
    ) -> std::result::Result<Part, String> {
        let mut buf = Vec::new();
        let mut seen_model = false;
        loop {
            buf.clear();
            let event = self.xml.read_event_into(&mut buf).map_err(|e| match e {
                quick_xml::Error::Io(e) => format!("read error: {e}"),
                e => {
                    format!("not well-formed XML ({e}): the file is damaged; export the 3MF again")
                }
            })?;
            match event {
                Event::Start(e) => {
                    let tag = self.open(&e, paths, counts)?;
                    seen_model |= tag == Tag::Model;
                    self.stack.push(tag);
                    if self.stack.len() > MAX_DEPTH {
                        return Err(format!("XML nested more than {MAX_DEPTH} deep"));
                    }
                }
                Event::Empty(e) => {
                    let tag = self.open(&e, paths, counts)?;
                    seen_model |= tag == Tag::Model;
                    self.close(tag)?;
                }
                Event::End(_) => {
                    let tag = self.stack.pop().unwrap_or(Tag::Other);
                    self.close(tag)?;
                }
                Event::Eof => break,
                _ => {}
            }
        }
        if !seen_model {
            return Err("no <model> element: this part is not a 3MF model".into());
        }
        let empty = Part {
            name: String::new(),
            unit: self.part.unit,
            objects: FxHashMap::default(),
            items: Vec::new(),
        };
        Ok(std::mem::replace(&mut self.part, empty))
    }

    /// Whether element `e` is the core element `name`.
    fn is(&self, e: &BytesStart, name: &str) -> bool {
        let (ns, local) = self.xml.resolver().resolve_element(e.name());
        local.as_ref() == name && matches!(ns, ResolveResult::Bound(Namespace(n)) if n == CORE)
    }

    /// Take the start of element `e` (or the whole of an empty one) inside the current element;
    /// what it is.
    fn open(
        &mut self,
        e: &BytesStart,
        paths: &mut Vec<String>,
        counts: &mut Counts,
    ) -> std::result::Result<Tag, String> {
        let parent = self.stack.last().copied();
        let tag = match parent {
            None if self.is(e, "model") => {
                self.model(e)?;
                Tag::Model
            }
            Some(Tag::Model) if self.is(e, "resources") => Tag::Resources,
            Some(Tag::Model) if self.is(e, "build") => Tag::Build,
            Some(Tag::Resources) if self.is(e, "object") => {
                self.object = Some(object(e)?);
                Tag::Object
            }
            Some(Tag::Object) if self.is(e, "mesh") => Tag::Mesh,
            Some(Tag::Object) if self.is(e, "components") => Tag::Components,
            Some(Tag::Mesh) if self.is(e, "vertices") => Tag::Vertices,
            Some(Tag::Mesh) if self.is(e, "triangles") => Tag::Triangles,
            Some(Tag::Vertices) if self.is(e, "vertex") => {
                self.vertex(e, counts)?;
                Tag::Other
            }
            Some(Tag::Triangles) if self.is(e, "triangle") => {
                self.triangle(e, counts)?;
                Tag::Other
            }
            Some(Tag::Components) if self.is(e, "component") => {
                let r = self.reference(e, paths)?;
                if let Some((_, o)) = &mut self.object {
                    o.components.push(r);
                }
                Tag::Other
            }
            Some(Tag::Build) if self.is(e, "item") => {
                let r = self.reference(e, paths)?;
                if self.root {
                    self.part.items.push(r);
                }
                Tag::Other
            }
            None => return Err("the root element is not a 3MF <model>".into()),
            _ => Tag::Other,
        };
        Ok(tag)
    }

    /// The end of an element: an object is complete.
    fn close(&mut self, tag: Tag) -> std::result::Result<(), String> {
        if tag == Tag::Object
            && let Some((id, o)) = self.object.take()
            && self.part.objects.insert(id, o).is_some()
        {
            return Err(format!("two objects have id {id}"));
        }
        Ok(())
    }

    /// `<model unit requiredextensions>`.
    fn model(&mut self, e: &BytesStart) -> std::result::Result<(), String> {
        if let Some(u) = attr(e, "unit") {
            self.part.unit = unit(&u)?;
        }
        for prefix in attr(e, "requiredextensions")
            .unwrap_or_default()
            .split_ascii_whitespace()
        {
            let q = format!("{prefix}:x");
            let (ns, _) = self.xml.resolver().resolve_element(QName(&q));
            let ResolveResult::Bound(Namespace(ns)) = ns else {
                return Err(format!(
                    "requiredextensions names the prefix {}, which no xmlns declares",
                    show(prefix.as_bytes())
                ));
            };
            if !HARMLESS.contains(&ns) {
                // The extension's name is the path segment after "3dmanufacturing/".
                let short = ns.split('/').skip_while(|s| *s != "3dmanufacturing").nth(1);
                return Err(format!(
                    "the file requires the 3MF extension '{}' ({}), which changes the geometry in \
                     a way buoyant does not read: export it without that extension (as plain \
                     meshes)",
                    short.unwrap_or(prefix),
                    ns.chars().take(120).collect::<String>()
                ));
            }
        }
        Ok(())
    }

    /// `<vertex x y z/>` of the current object.
    fn vertex(&mut self, e: &BytesStart, counts: &mut Counts) -> std::result::Result<(), String> {
        let Some((id, o)) = &mut self.object else {
            return Ok(());
        };
        let mut p = [0.0; 3];
        let values = attrs3(e, ["x", "y", "z"]);
        for (k, (a, v)) in ["x", "y", "z"].into_iter().zip(values).enumerate() {
            let v = v.ok_or_else(|| {
                format!(
                    "vertex {} of object {id} has no '{a}' attribute",
                    o.vertices.len()
                )
            })?;
            p[k] = finite(&v).ok_or_else(|| {
                format!(
                    "vertex {} of object {id}: {} is not a finite number",
                    o.vertices.len(),
                    show(v.as_bytes())
                )
            })?;
        }
        counts.vertices += 1;
        if counts.vertices > MAX_TEXT_TRIANGLES {
            return Err(format!(
                "more than {MAX_TEXT_TRIANGLES} vertices, the most buoyant reads from a 3MF file: \
                 decimate the mesh"
            ));
        }
        o.vertices.push(p);
        Ok(())
    }

    /// `<triangle v1 v2 v3/>` of the current object.
    fn triangle(&mut self, e: &BytesStart, counts: &mut Counts) -> std::result::Result<(), String> {
        let Some((id, o)) = &mut self.object else {
            return Ok(());
        };
        let t = o.triangles.len() + o.repeated;
        let mut v = [0u32; 3];
        let values = attrs3(e, ["v1", "v2", "v3"]);
        for (k, (a, s)) in ["v1", "v2", "v3"].into_iter().zip(values).enumerate() {
            let s =
                s.ok_or_else(|| format!("triangle {t} of object {id} has no '{a}' attribute"))?;
            let i = integer(s.as_bytes()).ok_or_else(|| {
                format!(
                    "triangle {t} of object {id}: {} is not a vertex index",
                    show(s.as_bytes())
                )
            })?;
            if !(0..o.vertices.len() as i64).contains(&i) {
                return Err(format!(
                    "triangle {t} of object {id} refers to vertex {i}, but the object has {} \
                     vertices (0 to {}); export the 3MF again",
                    o.vertices.len(),
                    o.vertices.len() as i64 - 1
                ));
            }
            v[k] = i as u32;
        }
        if v[0] == v[1] || v[1] == v[2] || v[2] == v[0] {
            o.repeated += 1;
            return Ok(());
        }
        counts.triangles += 1;
        if counts.triangles > MAX_TEXT_TRIANGLES {
            return Err(crate::mesh::read::too_many_triangles("a 3MF file"));
        }
        o.triangles.push(v);
        Ok(())
    }

    /// A component's or build item's `objectid`, `transform` and `p:path`.
    fn reference(
        &self,
        e: &BytesStart,
        paths: &mut Vec<String>,
    ) -> std::result::Result<Ref, String> {
        let what = e.local_name().as_ref().to_string();
        let id = attr(e, "objectid")
            .and_then(|s| integer(s.as_bytes()))
            .filter(|&i| i >= 0)
            .ok_or_else(|| format!("a {what} has no valid 'objectid' attribute"))?;
        let transform = match attr(e, "transform") {
            None => IDENTITY,
            Some(t) => transform(&t).ok_or_else(|| {
                format!(
                    "the {what} of object {id} has the transform {}: a transform is 12 finite \
                     numbers",
                    show(t.as_bytes())
                )
            })?,
        };
        let part = match self.path(e) {
            None => paths
                .iter()
                .position(|p| p.eq_ignore_ascii_case(&self.part.name))
                .unwrap_or(0),
            Some(p) => {
                let p = p.trim_start_matches('/').to_string();
                match paths.iter().position(|q| q.eq_ignore_ascii_case(&p)) {
                    Some(i) => i,
                    None => {
                        paths.push(p);
                        paths.len() - 1
                    }
                }
            }
        };
        Ok(Ref {
            part,
            id: id as u64,
            transform,
            at: self.at(),
        })
    }

    /// The production extension's `path` attribute of `e`.
    fn path(&self, e: &BytesStart) -> Option<String> {
        e.attributes().flatten().find_map(|a| {
            let (ns, local) = self.xml.resolver().resolve_attribute(a.key);
            let production = matches!(ns, ResolveResult::Bound(Namespace(n)) if n == PRODUCTION);
            (production && local.as_ref() == "path").then(|| a.value.to_string())
        })
    }
}

/// `<object id type name>`: its id and an empty object.
fn object(e: &BytesStart) -> std::result::Result<(u64, Object), String> {
    let id = attr(e, "id")
        .and_then(|s| integer(s.as_bytes()))
        .filter(|&i| i >= 0)
        .ok_or("an object has no valid 'id' attribute")?;
    Ok((
        id as u64,
        Object {
            name: attr(e, "name"),
            kind: attr(e, "type").unwrap_or_else(|| "model".into()),
            vertices: Vec::new(),
            triangles: Vec::new(),
            repeated: 0,
            components: Vec::new(),
        },
    ))
}

/// The unprefixed attribute `key` of `e`, as text.
fn attr(e: &BytesStart, key: &str) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == key)
        .map(|a| a.value.to_string())
}

/// The unprefixed attributes `keys` of `e` in one pass (the first of each, unchecked for
/// duplicates: vertices and triangles are most of a file, and a lookup per key made the attribute
/// scan its slowest part).
fn attrs3<'a>(e: &'a BytesStart, keys: [&str; 3]) -> [Option<Cow<'a, str>>; 3] {
    let mut out = [None, None, None];
    for a in e.attributes().with_checks(false).flatten() {
        if let Some(k) = keys.iter().position(|k| a.key.as_ref() == *k)
            && out[k].is_none()
        {
            out[k] = Some(a.value);
        }
    }
    out
}

/// A finite number attribute.
fn finite(s: &str) -> Option<f64> {
    number(s.trim().as_bytes())
        .filter(|x| x.is_finite())
        .map(|x| x + 0.0)
}

/// A transform attribute's 12 numbers.
fn transform(s: &str) -> Option<[f64; 12]> {
    let mut m = [0.0; 12];
    let mut it = s.split_ascii_whitespace();
    for v in &mut m {
        *v = finite(it.next()?)?;
    }
    it.next().is_none().then_some(m)
}

/// The unit a `<model unit>` names.
fn unit(s: &str) -> std::result::Result<DeclaredUnit, String> {
    let mm = match s {
        "micron" => 0.001,
        "millimeter" => 1.0,
        "centimeter" => 10.0,
        "inch" => 25.4,
        "foot" => 304.8,
        "meter" => 1000.0,
        _ => {
            return Err(format!(
                "unknown unit {}: 3MF units are micron, millimeter, centimeter, inch, foot and \
                 meter",
                show(s.as_bytes())
            ));
        }
    };
    let name = [
        "micron",
        "millimeter",
        "centimeter",
        "inch",
        "foot",
        "meter",
    ]
    .into_iter()
    .find(|n| *n == s)
    .unwrap_or("millimeter");
    Ok(DeclaredUnit { name, mm })
}

/// A reader counting the lines it has handed out, and refusing a run of more than [`MAX_RUN`]
/// bytes without `<` or `>` (the XML reader would hold it whole).
struct Counted<R> {
    r: R,
    lines: usize,
    run: usize,
}

impl<R: BufRead> Read for Counted<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = {
            let b = self.fill_buf()?;
            let n = b.len().min(buf.len());
            buf[..n].copy_from_slice(&b[..n]);
            n
        };
        self.consume(n);
        Ok(n)
    }
}

impl<R: BufRead> BufRead for Counted<R> {
    fn fill_buf(&mut self) -> std::io::Result<&[u8]> {
        if self.run > MAX_RUN {
            return Err(std::io::Error::other(format!(
                "a tag or text longer than {} KiB",
                MAX_RUN >> 10
            )));
        }
        self.r.fill_buf()
    }

    fn consume(&mut self, amt: usize) {
        if let Ok(b) = self.r.fill_buf() {
            let b = &b[..amt.min(b.len())];
            self.lines += b.iter().filter(|&&c| c == b'\n').count();
            self.run = match b.iter().rposition(|&c| c == b'<' || c == b'>') {
                Some(i) => b.len() - 1 - i,
                None => self.run + b.len(),
            };
        }
        self.r.consume(amt);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(xml: &str) -> std::result::Result<Part, String> {
        let r = BufReader::with_capacity(1 << 16, xml.as_bytes());
        let mut p = Parser::new(r, "3D/3dmodel.model", true);
        let mut paths = vec!["3D/3dmodel.model".to_string()];
        p.run(&mut paths, &mut Counts::default())
            .map_err(|m| format!("{}: {m}", p.at()))
    }

    const HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<model unit="inch" xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02">"#;

    #[test]
    fn objects_components_and_items_are_read() {
        let xml = format!(
            r#"{HEAD}<resources>
<object id="1" type="model" name="tri"><mesh><vertices><vertex x="0" y="0" z="0"/>
<vertex x="1" y="0" z="0"/><vertex x="0" y="1e0" z="-0"/></vertices>
<triangles><triangle v1="0" v2="1" v3="2"/><triangle v1="0" v2="0" v3="2"/></triangles></mesh></object>
<object id="2"><components><component objectid="1" transform="1 0 0 0 1 0 0 0 1 5 0 0"/></components></object>
</resources><build><item objectid="2"/></build></model>"#
        );
        let p = parse(&xml).unwrap();
        assert_eq!(p.unit.mm, 25.4);
        let o = &p.objects[&1];
        assert_eq!(o.triangles, [[0, 1, 2]]);
        assert_eq!((o.repeated, o.vertices.len()), (1, 3));
        assert_eq!(o.name.as_deref(), Some("tri"));
        assert_eq!(p.objects[&2].components[0].transform[9], 5.0);
        assert_eq!(p.items.len(), 1);
    }

    #[test]
    fn errors_name_the_object_triangle_and_place() {
        let xml = format!(
            "{HEAD}<resources>\n<object id=\"7\"><mesh><vertices><vertex x=\"0\" y=\"0\" z=\"0\"/>\
             </vertices>\n<triangles><triangle v1=\"0\" v2=\"1\" v3=\"5\"/></triangles></mesh>\
             </object></resources></model>"
        );
        let e = parse(&xml).err().unwrap();
        assert!(
            e.contains("triangle 0 of object 7 refers to vertex 1"),
            "{e}"
        );
        assert!(e.contains("line 4"), "{e}");
        let e = parse(&xml.replace("x=\"0\"", "x=\"nan\"")).err().unwrap();
        assert!(e.contains("'nan' is not a finite number"), "{e}");
        let e = parse(&xml.replace("unit=\"inch\"", "unit=\"furlong\""))
            .err()
            .unwrap();
        assert!(e.contains("unknown unit 'furlong'"), "{e}");
        let e = parse(&format!("{HEAD}<resources><object id=\"1\"><mesh></model>"))
            .err()
            .unwrap();
        assert!(e.contains("not well-formed"), "{e}");
    }

    #[test]
    fn required_extensions_that_change_geometry_are_refused() {
        let b = r#"<model xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02" xmlns:b="http://schemas.microsoft.com/3dmanufacturing/beamlattice/2017/02" requiredextensions="b"></model>"#;
        let e = parse(b).err().unwrap();
        assert!(e.contains("beamlattice"), "{e}");
        let m = r#"<model xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02" xmlns:m="http://schemas.microsoft.com/3dmanufacturing/material/2015/02" requiredextensions="m"></model>"#;
        assert!(parse(m).is_ok());
    }

    #[test]
    fn a_huge_tag_is_refused_without_holding_it() {
        let xml = format!("{HEAD}<resources a=\"{}\"/></model>", "1".repeat(3 << 20));
        let e = parse(&xml).err().unwrap();
        assert!(e.contains("longer than 1024 KiB"), "{e}");
    }
}
