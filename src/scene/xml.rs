//! A minimal XML tree with byte offsets, read by quick-xml. Only what the RAY format uses:
//! elements and attributes; text other than whitespace, and DTDs, are errors.

use quick_xml::events::{BytesStart, Event};
use quick_xml::Reader;

use crate::error::{SceneError, SourceMap};

/// One attribute with the byte offset of its name.
#[derive(Debug, Clone)]
pub struct XmlAttribute {
    pub name: String,
    pub value: String,
    pub offset: usize,
}

/// One element with the byte offset of its `<`.
#[derive(Debug, Clone)]
pub struct XmlElement {
    pub name: String,
    pub offset: usize,
    pub attributes: Vec<XmlAttribute>,
    pub children: Vec<XmlElement>,
}

/// The deepest nesting of elements accepted.
const MAX_DEPTH: usize = 64;

/// Parses `text` into its root element.
///
/// # Errors
/// A located error for malformed XML, text content, a second root element or no root.
pub fn parse(text: &str, source: &SourceMap) -> Result<XmlElement, SceneError> {
    // quick-xml skips a UTF-8 byte order mark without counting it in its positions: strip it
    // here and add its length to every offset, so that offsets stay offsets into `text`.
    let (body, base) = match text.strip_prefix('\u{feff}') {
        Some(rest) => (rest, text.len() - rest.len()),
        None => (text, 0),
    };
    let mut reader = Reader::from_str(body);
    reader.config_mut().check_end_names = true;
    reader.config_mut().expand_empty_elements = false;
    let mut stack: Vec<XmlElement> = Vec::new();
    let mut root: Option<XmlElement> = None;
    loop {
        let start = base + reader.buffer_position() as usize;
        let event = reader.read_event().map_err(|e| {
            let at = base + reader.error_position() as usize;
            if matches!(e, quick_xml::Error::Syntax(quick_xml::errors::SyntaxError::UnclosedTag)) {
                if let Some(quote) = unclosed_quote(text, at) {
                    return source.error(quote, "malformed XML: this quote opens an attribute value that is never closed");
                }
            }
            source.error(at, format!("malformed XML: {}", describe_xml_error(&e)))
        })?;
        match event {
            Event::Start(tag) => {
                let element = element(&tag, start, text, source)?;
                if stack.is_empty() && root.is_some() {
                    return Err(source.error(start, "a second root element: the file must hold one <TurboRAY> element"));
                }
                // The format nests 6 deep; a limit keeps the tree (dropped recursively) small.
                if stack.len() >= MAX_DEPTH {
                    return Err(source.error(start, format!("elements nested more than {MAX_DEPTH} deep")));
                }
                stack.push(element);
            }
            Event::Empty(tag) => {
                let element = element(&tag, start, text, source)?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(element),
                    None if root.is_none() => root = Some(element),
                    None => return Err(source.error(start, "a second root element: the file must hold one <TurboRAY> element")),
                }
            }
            Event::End(_) => {
                let done = stack.pop().expect("quick-xml checks end tags");
                match stack.last_mut() {
                    Some(parent) => parent.children.push(done),
                    None => root = Some(done),
                }
            }
            Event::Text(t) => {
                let raw: &[u8] = t.as_ref();
                if let Some(i) = raw.iter().position(|b| !b.is_ascii_whitespace()) {
                    let content = String::from_utf8_lossy(&raw[i..]);
                    let line = content.lines().next().unwrap_or_default().trim_end();
                    let shown: String = line.chars().take(40).collect();
                    let more = if shown.len() < line.len() { "…" } else { "" };
                    return Err(source
                        .error(start + i, format!("unexpected text \"{shown}{more}\": the RAY format has only elements and attributes")));
                }
            }
            Event::CData(_) => return Err(source.error(start, "unexpected CDATA section")),
            Event::DocType(_) => return Err(source.error(start, "a DOCTYPE is not allowed in a RAY file")),
            Event::Comment(_) | Event::Decl(_) | Event::PI(_) => {}
            Event::Eof => {
                if let Some(open) = stack.last() {
                    return Err(source.error(open.offset, format!("<{}> is never closed", open.name)));
                }
                return root.ok_or_else(|| source.error(0, "the file holds no XML element (expected <TurboRAY>)"));
            }
        }
    }
}

fn element(tag: &BytesStart<'_>, start: usize, text: &str, source: &SourceMap) -> Result<XmlElement, SceneError> {
    let name = String::from_utf8_lossy(tag.name().as_ref()).into_owned();
    // `<Sphere radius="1"/ >`: quick-xml sees a start tag whose last attribute is "/".
    let raw: &[u8] = tag.as_ref();
    let trimmed = raw.len() - raw.iter().rev().take_while(|b| b.is_ascii_whitespace()).count();
    if trimmed > 0 && raw[trimmed - 1] == b'/' && trimmed < raw.len() {
        return Err(source.error(
            start + trimmed,
            format!("malformed XML in <{}>: an empty element ends with \"/>\", with no space between", name.trim_end_matches('/')),
        ));
    }
    // quick-xml takes everything up to a space as the name: `< Scene>`.
    if name.is_empty() {
        return Err(source.error(start, "malformed XML: '<' must be followed by an element name, with no space"));
    }
    if let Some(bad) = name.chars().find(|c| !(c.is_alphanumeric() || matches!(c, '_' | '-' | '.' | ':'))) {
        return Err(source.error(start, format!("malformed XML: \"{name}\" is not an element name ('{bad}' is not allowed)")));
    }
    // The tag's bytes start right after '<'.
    let tag_offset = start + 1;
    let base = raw.as_ptr() as usize;
    let mut attributes = Vec::new();
    for attribute in tag.attributes().with_checks(true) {
        let attribute = attribute.map_err(|e| {
            let (at, what) = match &e {
                quick_xml::events::attributes::AttrError::ExpectedEq(p) => (*p, "expected '=' after an attribute name"),
                quick_xml::events::attributes::AttrError::ExpectedValue(p) => (*p, "expected a quoted attribute value"),
                quick_xml::events::attributes::AttrError::UnquotedValue(p) => (*p, "attribute values must be quoted"),
                quick_xml::events::attributes::AttrError::ExpectedQuote(p, _) => (*p, "an attribute value is not closed by its quote"),
                quick_xml::events::attributes::AttrError::Duplicated(p, _) => {
                    let key: String = String::from_utf8_lossy(raw.get(*p..).unwrap_or_default())
                        .chars()
                        .take_while(|c| *c != '=' && !c.is_whitespace())
                        .collect();
                    let what = format!("malformed XML in <{name}>: the attribute \"{key}\" appears twice");
                    return source.error(tag_offset + p, what);
                }
            };
            source.error(tag_offset + at, format!("malformed XML in <{name}>: {what}"))
        })?;
        let key_ptr = attribute.key.as_ref().as_ptr() as usize;
        let offset = tag_offset + key_ptr.saturating_sub(base);
        let attr_name = String::from_utf8_lossy(attribute.key.as_ref()).into_owned();
        // Where the raw value starts in the text (the attribute's name when unknown).
        let value_offset =
            (attribute.value.as_ptr() as usize).checked_sub(base).filter(|&d| d <= raw.len()).map_or(offset, |d| tag_offset + d);
        let value = attribute
            .unescape_value()
            .map_err(|e| {
                use quick_xml::escape::EscapeError;
                let (at, what) = match &e {
                    quick_xml::Error::Escape(EscapeError::UnrecognizedEntity(range, entity)) => (
                        value_offset + range.start.saturating_sub(1),
                        format!(
                            "unknown entity \"&{entity};\" in the value of \"{attr_name}\" \
                             (XML has only &amp; &lt; &gt; &quot; &apos; and &#N;)"
                        ),
                    ),
                    quick_xml::Error::Escape(EscapeError::UnterminatedEntity(range)) => {
                        (value_offset + range.start, format!("a \"&\" in the value of \"{attr_name}\" starts no entity (write & as &amp;)"))
                    }
                    quick_xml::Error::Escape(EscapeError::InvalidCharRef(reason)) => {
                        (offset, format!("an invalid character reference in the value of \"{attr_name}\": {reason}"))
                    }
                    other => (offset, format!("malformed value of attribute \"{attr_name}\": {other}")),
                };
                source.error(at, format!("malformed XML in <{name}>: {what}"))
            })?
            .into_owned();
        attributes.push(XmlAttribute { name: attr_name, value, offset: offset.min(text.len()) });
    }
    Ok(XmlElement { name, offset: start, attributes, children: Vec::new() })
}

/// The offset of the quote that opens an attribute value never closed, in the tag that
/// starts at byte `at` and runs to the end of `text` (quick-xml reports such a tag as not
/// closed by '>', at its '<').
fn unclosed_quote(text: &str, at: usize) -> Option<usize> {
    let mut open: Option<(usize, char)> = None;
    for (i, c) in text.get(at..)?.char_indices() {
        match open {
            Some((_, q)) if c == q => open = None,
            Some(_) => {}
            None if c == '"' || c == '\'' => open = Some((at + i, c)),
            None if c == '>' => return None,
            None => {}
        }
    }
    open.map(|(i, _)| i)
}

fn describe_xml_error(e: &quick_xml::Error) -> String {
    use quick_xml::errors::{IllFormedError, SyntaxError};
    match e {
        quick_xml::Error::Syntax(s) => match s {
            SyntaxError::InvalidBangMarkup => "a '<!' that starts no comment, CDATA or DOCTYPE".into(),
            SyntaxError::UnclosedPIOrXmlDecl => "an unclosed '<?'".into(),
            SyntaxError::UnclosedComment => "an unclosed comment".into(),
            SyntaxError::UnclosedDoctype => "an unclosed DOCTYPE".into(),
            SyntaxError::UnclosedCData => "an unclosed CDATA section".into(),
            SyntaxError::UnclosedTag => "a tag is not closed by '>'".into(),
        },
        quick_xml::Error::IllFormed(i) => match i {
            IllFormedError::MismatchedEndTag { expected, found } => {
                format!("found </{found}> where </{expected}> was expected")
            }
            IllFormedError::UnmatchedEndTag(name) => format!("</{name}> closes no open element"),
            IllFormedError::MissingEndTag(name) => format!("<{name}> is never closed"),
            other => other.to_string(),
        },
        other => other.to_string(),
    }
}
