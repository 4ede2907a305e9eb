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

/// Parses `text` into its root element.
///
/// # Errors
/// A located error for malformed XML, text content, a second root element or no root.
pub fn parse(text: &str, source: &SourceMap) -> Result<XmlElement, SceneError> {
    let mut reader = Reader::from_str(text);
    reader.config_mut().check_end_names = true;
    reader.config_mut().expand_empty_elements = false;
    let mut stack: Vec<XmlElement> = Vec::new();
    let mut root: Option<XmlElement> = None;
    loop {
        let start = reader.buffer_position() as usize;
        let event = reader.read_event().map_err(|e| {
            let at = reader.error_position() as usize;
            source.error(at, format!("malformed XML: {}", describe_xml_error(&e)))
        })?;
        match event {
            Event::Start(tag) => {
                let element = element(&tag, start, text, source)?;
                if stack.is_empty() && root.is_some() {
                    return Err(source.error(start, "a second root element: the file must hold one <TurboRAY> element"));
                }
                stack.push(element);
            }
            Event::Empty(tag) => {
                let element = element(&tag, start, text, source)?;
                match stack.last_mut() {
                    Some(parent) => parent.children.push(element),
                    None if root.is_none() => root = Some(element),
                    None => {
                        return Err(source.error(start, "a second root element: the file must hold one <TurboRAY> element"))
                    }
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
                let raw = t.as_ref();
                if let Some(i) = raw.iter().position(|b| !b.is_ascii_whitespace()) {
                    return Err(source.error(start + i, "unexpected text: the RAY format has only elements and attributes"));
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
    // The tag's bytes start right after '<'.
    let tag_offset = start + 1;
    let base = tag.as_ref().as_ptr() as usize;
    let mut attributes = Vec::new();
    for attribute in tag.attributes().with_checks(true) {
        let attribute = attribute.map_err(|e| {
            let (at, what) = match &e {
                quick_xml::events::attributes::AttrError::ExpectedEq(p) => (*p, "expected '=' after an attribute name"),
                quick_xml::events::attributes::AttrError::ExpectedValue(p) => (*p, "expected a quoted attribute value"),
                quick_xml::events::attributes::AttrError::UnquotedValue(p) => (*p, "attribute values must be quoted"),
                quick_xml::events::attributes::AttrError::ExpectedQuote(p, _) => (*p, "an attribute value is not closed by its quote"),
                quick_xml::events::attributes::AttrError::Duplicated(p, _) => (*p, "an attribute appears twice"),
            };
            source.error(tag_offset + at, format!("malformed XML in <{name}>: {what}"))
        })?;
        let key_ptr = attribute.key.as_ref().as_ptr() as usize;
        let offset = tag_offset + key_ptr.saturating_sub(base);
        let attr_name = String::from_utf8_lossy(attribute.key.as_ref()).into_owned();
        let value = attribute
            .unescape_value()
            .map_err(|e| source.error(offset, format!("malformed value of attribute \"{attr_name}\": {e}")))?
            .into_owned();
        attributes.push(XmlAttribute { name: attr_name, value, offset: offset.min(text.len()) });
    }
    Ok(XmlElement { name, offset: start, attributes, children: Vec::new() })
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
