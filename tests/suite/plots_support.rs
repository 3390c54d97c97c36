//! A tiny well-formedness checker for the SVG and HTML we write, shared by
//! the plot and HTML tests (`use crate::plots_support as support;`).
//! Written by hand because it only has to check balance and escaping of
//! our own regular output, not parse arbitrary XML.

#![allow(dead_code)]

/// HTML elements without a closing tag.
const VOID: [&str; 4] = ["meta", "br", "img", "hr"];

/// Checks that tags are balanced and properly nested, attribute values are
/// quoted, and every `&` starts an entity; `html` allows void elements and
/// the doctype, and treats `<style>` content as raw text.
pub fn check_well_formed(doc: &str, html: bool) -> Result<(), String> {
    let bytes = doc.as_bytes();
    let mut stack: Vec<String> = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'<' => {
                let rest = &doc[i..];
                if rest.starts_with("<!--") {
                    let end = rest.find("-->").ok_or("unterminated comment")?;
                    i += end + 3;
                    continue;
                }
                if rest.starts_with("<?") || (html && rest.starts_with("<!DOCTYPE")) {
                    i += rest.find('>').ok_or("unterminated declaration")? + 1;
                    continue;
                }
                let end = tag_end(rest).ok_or_else(|| format!("unterminated tag at byte {i}"))?;
                let tag = &rest[1..end];
                if let Some(name) = tag.strip_prefix('/') {
                    let name = name.trim();
                    match stack.pop() {
                        Some(open) if open == name => {}
                        Some(open) => return Err(format!("</{name}> closes <{open}> at byte {i}")),
                        None => return Err(format!("</{name}> without opening at byte {i}")),
                    }
                } else {
                    let self_closing = tag.ends_with('/');
                    let body = tag.trim_end_matches('/');
                    let name: String = body
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                        .collect();
                    if name.is_empty() {
                        return Err(format!("bad tag <{tag}> at byte {i}"));
                    }
                    check_attributes(&body[name.len()..]).map_err(|e| format!("<{name}>: {e}"))?;
                    let void = html && VOID.contains(&name.as_str());
                    if !self_closing && !void {
                        if html && name == "style" {
                            let close = rest.find("</style>").ok_or("unterminated <style>")?;
                            i += close + "</style>".len();
                            continue;
                        }
                        stack.push(name);
                    }
                }
                i += end + 1;
            }
            b'&' => {
                let rest = &doc[i..];
                let semi = rest
                    .find(';')
                    .filter(|&s| s <= 8)
                    .ok_or_else(|| format!("bare & at byte {i}"))?;
                let entity = &rest[1..semi];
                let named = ["amp", "lt", "gt", "quot", "apos", "#39"].contains(&entity);
                let numeric =
                    entity.starts_with('#') && entity[1..].chars().all(|c| c.is_ascii_digit());
                if !(named || numeric) {
                    return Err(format!("unknown entity &{entity}; at byte {i}"));
                }
                i += semi + 1;
            }
            b'>' => return Err(format!("bare > at byte {i}")),
            _ => i += 1,
        }
    }
    match stack.pop() {
        Some(open) => Err(format!("<{open}> never closed")),
        None => Ok(()),
    }
}

/// Index of the `>` ending the tag at the start of `rest`, skipping quoted values.
fn tag_end(rest: &str) -> Option<usize> {
    let mut quote = None;
    for (k, c) in rest.char_indices().skip(1) {
        match (quote, c) {
            (None, '"') | (None, '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '>') => return Some(k),
            (None, '<') => return None,
            _ => {}
        }
    }
    None
}

fn check_attributes(attrs: &str) -> Result<(), String> {
    let mut rest = attrs.trim();
    while !rest.is_empty() {
        let eq = rest
            .find('=')
            .ok_or_else(|| format!("attribute without value: {rest}"))?;
        let name = rest[..eq].trim();
        if name.is_empty()
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == ':')
        {
            return Err(format!("bad attribute name {name:?}"));
        }
        let after = &rest[eq + 1..];
        let q = after.chars().next().ok_or("missing value")?;
        if q != '"' {
            return Err(format!("unquoted value of {name}"));
        }
        let close = after[1..].find('"').ok_or("unterminated value")?;
        let value = &after[1..1 + close];
        if value.contains('<') {
            return Err(format!("raw < in value of {name}"));
        }
        rest = after[close + 2..].trim_start();
    }
    Ok(())
}

#[test]
fn checker_accepts_good_and_rejects_bad_documents() {
    assert!(check_well_formed(
        "<svg a=\"1\"><g><line x=\"2\"/></g><text>a &amp; b</text></svg>",
        false
    )
    .is_ok());
    assert!(check_well_formed(
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><style>a > b {}</style></head></html>",
        true
    )
    .is_ok());
    for bad in [
        "<svg><g></svg>",
        "<svg></g>",
        "<svg>",
        "<svg>a & b</svg>",
        "<svg>a > b</svg>",
        "<svg a=1></svg>",
        "<svg a=\"<\"></svg>",
        "<svg>&bogus;</svg>",
    ] {
        assert!(check_well_formed(bad, false).is_err(), "accepted {bad}");
    }
}
