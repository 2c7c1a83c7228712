//! The API reference of `tpmddn.v1`, written from the protos' own comments
//! ([`FILE_DESCRIPTOR_SET`], with its source info): one Markdown page per service (its RPCs,
//! then every message and enum its RPCs reach, fields with their numbers, types and comments)
//! and an index. `tpmddn api reference --out docs/api` writes them; a test keeps the committed
//! pages equal to what the protos give.

use std::collections::{BTreeMap, BTreeSet};

use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{
    DescriptorProto, EnumDescriptorProto, FieldDescriptorProto, FileDescriptorProto,
    FileDescriptorSet,
};
use tpmddn_core::CoreError;

use crate::FILE_DESCRIPTOR_SET;

/// The package the reference covers.
const PACKAGE: &str = "tpmddn.v1";

// Field numbers of `FileDescriptorProto`, `DescriptorProto`, `EnumDescriptorProto` and
// `ServiceDescriptorProto` in source-info paths.
const FILE_MESSAGE: i32 = 4;
const FILE_ENUM: i32 = 5;
const FILE_SERVICE: i32 = 6;
const MESSAGE_FIELD: i32 = 2;
const MESSAGE_NESTED: i32 = 3;
const MESSAGE_ENUM: i32 = 4;
const ENUM_VALUE: i32 = 2;
const SERVICE_METHOD: i32 = 2;

/// One page of the reference: its file name (`arena.md`, ...) and its Markdown.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Page {
    /// File name under the reference's folder.
    pub name: String,
    /// The page.
    pub markdown: String,
}

/// A message or enum of the package, with the comments of its file.
enum Definition<'a> {
    Message(&'a DescriptorProto, Vec<i32>, &'a Comments),
    Enum(&'a EnumDescriptorProto, Vec<i32>, &'a Comments),
}

/// Leading comments by source-info path, of one file.
type Comments = BTreeMap<Vec<i32>, String>;

fn comments_of(file: &FileDescriptorProto) -> Comments {
    let mut out = Comments::new();
    if let Some(info) = &file.source_code_info {
        for l in &info.location {
            // `// text` lines come as ` text`: drop that one space from each line.
            let text = l
                .leading_comments()
                .lines()
                .map(|line| line.strip_prefix(' ').unwrap_or(line))
                .collect::<Vec<_>>()
                .join("\n");
            let text = text.trim();
            if !text.is_empty() {
                out.insert(l.path.clone(), text.to_string());
            }
        }
    }
    out
}

fn comment(comments: &Comments, path: &[i32]) -> String {
    let text = comments.get(path).map(String::as_str).unwrap_or_default();
    // Lint directives are for buf, not for readers.
    text.lines()
        .filter(|l| !l.trim_start().starts_with("buf:lint:"))
        .map(str::trim_end)
        .collect::<Vec<_>>()
        .join("\n")
}

fn one_line(text: &str) -> String {
    text.split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace('|', "\\|")
}

/// `text` up to the end of its first sentence.
fn first_sentence(text: &str) -> &str {
    text.find(". ").map_or(text, |i| &text[..=i])
}

/// Every message and enum of the package by full name (`.tpmddn.v1.Run`).
fn definitions<'a>(
    files: &'a [(FileDescriptorProto, Comments)],
) -> BTreeMap<String, Definition<'a>> {
    fn walk<'a>(
        prefix: &str,
        message: &'a DescriptorProto,
        path: Vec<i32>,
        comments: &'a Comments,
        out: &mut BTreeMap<String, Definition<'a>>,
    ) {
        let name = format!("{prefix}.{}", message.name());
        for (i, nested) in message.nested_type.iter().enumerate() {
            let mut p = path.clone();
            p.extend([MESSAGE_NESTED, i as i32]);
            walk(&name, nested, p, comments, out);
        }
        for (i, e) in message.enum_type.iter().enumerate() {
            let mut p = path.clone();
            p.extend([MESSAGE_ENUM, i as i32]);
            out.insert(
                format!("{name}.{}", e.name()),
                Definition::Enum(e, p, comments),
            );
        }
        out.insert(name, Definition::Message(message, path, comments));
    }
    let mut out = BTreeMap::new();
    for (file, comments) in files {
        let prefix = format!(".{}", file.package());
        for (i, m) in file.message_type.iter().enumerate() {
            walk(&prefix, m, vec![FILE_MESSAGE, i as i32], comments, &mut out);
        }
        for (i, e) in file.enum_type.iter().enumerate() {
            out.insert(
                format!("{prefix}.{}", e.name()),
                Definition::Enum(e, vec![FILE_ENUM, i as i32], comments),
            );
        }
    }
    out
}

fn short(full: &str) -> &str {
    full.strip_prefix(&format!(".{PACKAGE}.")).unwrap_or(full)
}

fn anchor(full: &str) -> String {
    short(full).to_lowercase().replace('.', "-")
}

fn type_name(field: &FieldDescriptorProto) -> String {
    let t = match field.r#type() {
        Type::Message | Type::Enum => {
            let name = field.type_name();
            if name.starts_with(&format!(".{PACKAGE}.")) {
                format!("[`{}`](#{})", short(name), anchor(name))
            } else {
                format!("`{}`", name.trim_start_matches('.'))
            }
        }
        other => format!(
            "`{}`",
            other
                .as_str_name()
                .trim_start_matches("TYPE_")
                .to_lowercase()
        ),
    };
    match (field.label(), field.proto3_optional()) {
        (Label::Repeated, _) => format!("repeated {t}"),
        (_, true) => format!("optional {t}"),
        _ => t,
    }
}

/// The package's messages and enums reachable from `roots` (full names), in name order.
fn reachable(roots: &[String], defs: &BTreeMap<String, Definition<'_>>) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut todo: Vec<String> = roots.to_vec();
    while let Some(name) = todo.pop() {
        if !seen.insert(name.clone()) {
            continue;
        }
        if let Some(Definition::Message(m, _, _)) = defs.get(&name) {
            for f in &m.field {
                if defs.contains_key(f.type_name()) {
                    todo.push(f.type_name().to_string());
                }
            }
            // Map entries and nested types a field names are reached through the field.
        }
    }
    seen.retain(|n| defs.contains_key(n));
    seen
}

fn write_definition(out: &mut String, name: &str, def: &Definition<'_>) {
    match def {
        Definition::Message(m, path, comments) => {
            if m.options.as_ref().is_some_and(|o| o.map_entry()) {
                return;
            }
            out.push_str(&format!(
                "<a id=\"{}\"></a>\n\n### {}\n\n",
                anchor(name),
                short(name)
            ));
            let text = comment(comments, path);
            if !text.is_empty() {
                out.push_str(&format!("{text}\n\n"));
            }
            if m.field.is_empty() {
                out.push_str("No fields.\n\n");
                return;
            }
            out.push_str("| field | number | type | description |\n|---|---:|---|---|\n");
            for (i, f) in m.field.iter().enumerate() {
                let mut p = path.clone();
                p.extend([MESSAGE_FIELD, i as i32]);
                out.push_str(&format!(
                    "| `{}` | {} | {} | {} |\n",
                    f.name(),
                    f.number(),
                    type_name(f),
                    one_line(&comment(comments, &p))
                ));
            }
            out.push('\n');
        }
        Definition::Enum(e, path, comments) => {
            out.push_str(&format!(
                "<a id=\"{}\"></a>\n\n### {} (enum)\n\n",
                anchor(name),
                short(name)
            ));
            let text = comment(comments, path);
            if !text.is_empty() {
                out.push_str(&format!("{text}\n\n"));
            }
            out.push_str("| value | number | description |\n|---|---:|---|\n");
            for (i, v) in e.value.iter().enumerate() {
                let mut p = path.clone();
                p.extend([ENUM_VALUE, i as i32]);
                out.push_str(&format!(
                    "| `{}` | {} | {} |\n",
                    v.name(),
                    v.number(),
                    one_line(&comment(comments, &p))
                ));
            }
            out.push('\n');
        }
    }
}

/// The reference's pages: `README.md` (the index) and one per service of `tpmddn.v1`, named
/// after the service in lower case. `Internal` when the embedded descriptor set cannot be read.
pub fn api_reference() -> Result<Vec<Page>, CoreError> {
    let set = FileDescriptorSet::decode(FILE_DESCRIPTOR_SET)
        .map_err(|e| CoreError::internal(format!("the embedded descriptor set: {e}")))?;
    let files: Vec<(FileDescriptorProto, Comments)> = set
        .file
        .into_iter()
        .filter(|f| f.package() == PACKAGE)
        .map(|f| {
            let c = comments_of(&f);
            (f, c)
        })
        .collect();
    let defs = definitions(&files);
    let mut pages = Vec::new();
    let mut index: String = format!(
        "# API reference: `{PACKAGE}`\n\nWritten from the protos' comments by `tpmddn api reference \
         --out docs/api` (`crates/proto/src/reference.rs`); do not edit. The compatibility \
         promise is `docs/api.md`.\n\n| service | proto | what it does |\n|---|---|---|\n"
    );
    let mut rows = Vec::new();
    for (file, comments) in &files {
        for (si, service) in file.service.iter().enumerate() {
            let path = vec![FILE_SERVICE, si as i32];
            let about = comment(comments, &path);
            let name = format!("{}.md", service.name().to_lowercase());
            rows.push(format!(
                "| [`{}`]({name}) | `proto/{}` | {} |\n",
                service.name(),
                file.name(),
                first_sentence(&one_line(&about))
            ));
            let mut md = format!(
                "# `{PACKAGE}.{}`\n\nFrom `proto/{}`. Written from the protos' comments; do not \
                 edit.\n\n",
                service.name(),
                file.name()
            );
            if !about.is_empty() {
                md.push_str(&format!("{about}\n\n"));
            }
            md.push_str("## RPCs\n\n");
            let mut roots = Vec::new();
            for (mi, m) in service.method.iter().enumerate() {
                let mut p = path.clone();
                p.extend([SERVICE_METHOD, mi as i32]);
                let stream = |yes: bool| if yes { "stream " } else { "" };
                md.push_str(&format!(
                    "### {}\n\n`rpc {}({}{}) returns ({}{})`: [`{}`](#{}) → [`{}`](#{})\n\n",
                    m.name(),
                    m.name(),
                    stream(m.client_streaming()),
                    short(m.input_type()),
                    stream(m.server_streaming()),
                    short(m.output_type()),
                    short(m.input_type()),
                    anchor(m.input_type()),
                    short(m.output_type()),
                    anchor(m.output_type()),
                ));
                let text = comment(comments, &p);
                if !text.is_empty() {
                    md.push_str(&format!("{text}\n\n"));
                }
                roots.push(m.input_type().to_string());
                roots.push(m.output_type().to_string());
            }
            md.push_str("## Messages and enums\n\n");
            for def in reachable(&roots, &defs) {
                write_definition(&mut md, &def, &defs[&def]);
            }
            pages.push(Page {
                name,
                markdown: md.trim_end().to_string() + "\n",
            });
        }
    }
    rows.sort();
    index.extend(rows);
    pages.push(Page {
        name: "README.md".into(),
        markdown: index,
    });
    Ok(pages)
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;

    /// The committed reference (`docs/api/`) is what the protos give: run `tpmddn api
    /// reference --out docs/api` after changing a proto.
    #[test]
    fn the_committed_reference_matches_the_protos() {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../docs/api");
        let pages = api_reference().unwrap();
        assert!(pages.len() > 10, "one page per service and an index");
        for page in &pages {
            let committed = std::fs::read_to_string(dir.join(&page.name)).unwrap_or_default();
            assert!(
                committed == page.markdown,
                "docs/api/{} is stale: run `tpmddn api reference --out docs/api`",
                page.name
            );
        }
        let mut committed: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".md"))
            .collect();
        committed.sort();
        let mut written: Vec<String> = pages.iter().map(|p| p.name.clone()).collect();
        written.sort();
        assert_eq!(
            committed, written,
            "docs/api/ holds the reference's pages only"
        );
    }

    #[test]
    fn a_page_lists_every_rpc_and_the_fields_they_reach() {
        let pages = api_reference().unwrap();
        let arena = pages.iter().find(|p| p.name == "arena.md").unwrap();
        for rpc in [
            "StartEvaluation",
            "Play",
            "GetEvaluation",
            "CancelEvaluation",
        ] {
            assert!(arena.markdown.contains(&format!("### {rpc}\n")), "{rpc}");
        }
        // Reached through Evaluation.sensors, two messages away from the RPCs.
        assert!(arena.markdown.contains("| `step_deadline_ms` |"));
        assert!(
            !arena.markdown.contains("buf:lint"),
            "lint directives are not shown"
        );
    }
}
