//! The small XML parser the VTU reader needs: elements, attributes, text
//! ranges and the raw `<AppendedData>` section, with byte offsets for errors.

pub struct Element {
    pub name: String,
    attrs: Vec<(String, String)>,
    /// Byte ranges of this element's own text (not its children's).
    text: Vec<(usize, usize)>,
    children: Vec<usize>,
    /// Byte offset of the start tag.
    pub at: usize,
    /// For `<AppendedData>`: the byte after the `_` marker.
    pub data_start: usize,
}

impl Element {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.as_str())
    }
    pub fn text<'a>(&self, bytes: &'a [u8]) -> std::borrow::Cow<'a, str> {
        match self.text.as_slice() {
            [(a, b)] => String::from_utf8_lossy(&bytes[*a..*b]),
            rs => {
                let mut s = String::new();
                for &(a, b) in rs {
                    s.push_str(&String::from_utf8_lossy(&bytes[a..b]));
                    s.push(' ');
                }
                std::borrow::Cow::Owned(s)
            }
        }
    }
}

pub struct Doc {
    els: Vec<Element>,
}

impl Doc {
    pub fn root(&self) -> &Element {
        &self.els[0]
    }
    pub fn children<'a>(
        &'a self,
        el: &'a Element,
        name: &'a str,
    ) -> impl Iterator<Item = &'a Element> + 'a {
        el.children
            .iter()
            .map(|&i| &self.els[i])
            .filter(move |e| e.name == name)
    }
    pub fn child<'a>(&'a self, el: &'a Element, name: &'a str) -> Option<&'a Element> {
        self.children(el, name).next()
    }
}

fn find(b: &[u8], from: usize, pat: &[u8]) -> Option<usize> {
    b.get(from..)?
        .windows(pat.len())
        .position(|w| w == pat)
        .map(|p| p + from)
}

fn unescape(s: &str) -> String {
    if !s.contains('&') {
        return s.to_string();
    }
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

fn is_name(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'.' | b':')
}

/// Parse a document; errors carry the byte offset where they were found.
pub fn parse(b: &[u8]) -> Result<Doc, (usize, String)> {
    let mut els: Vec<Element> = Vec::new();
    let mut stack: Vec<usize> = Vec::new();
    let mut i = 0usize;
    let mut done = false;
    while i < b.len() && !done {
        if b[i] != b'<' {
            let end = b[i..]
                .iter()
                .position(|&c| c == b'<')
                .map_or(b.len(), |p| p + i);
            if let Some(&top) = stack.last() {
                els[top].text.push((i, end));
            } else if !b[i..end].iter().all(|c| c.is_ascii_whitespace()) {
                return Err((i, "text outside the root element".into()));
            }
            i = end;
            continue;
        }
        let rest = &b[i..];
        if rest.starts_with(b"<?") {
            i = find(b, i, b"?>").ok_or((i, "unterminated <?".to_string()))? + 2;
        } else if rest.starts_with(b"<!--") {
            i = find(b, i, b"-->").ok_or((i, "unterminated comment".to_string()))? + 3;
        } else if rest.starts_with(b"<![CDATA[") {
            let end = find(b, i, b"]]>").ok_or((i, "unterminated CDATA".to_string()))?;
            if let Some(&top) = stack.last() {
                els[top].text.push((i + 9, end));
            }
            i = end + 3;
        } else if rest.starts_with(b"<!") {
            i = find(b, i, b">").ok_or((i, "unterminated <!".to_string()))? + 1;
        } else if rest.starts_with(b"</") {
            let mut j = i + 2;
            while j < b.len() && is_name(b[j]) {
                j += 1;
            }
            let name = String::from_utf8_lossy(&b[i + 2..j]).into_owned();
            let Some(top) = stack.pop() else {
                return Err((i, format!("closing tag </{name}> without an open element")));
            };
            if els[top].name != name {
                return Err((
                    i,
                    format!("closing tag </{name}> does not match <{}>", els[top].name),
                ));
            }
            i = find(b, j, b">").ok_or((i, "unterminated closing tag".to_string()))? + 1;
            if stack.is_empty() {
                done = true;
            }
        } else {
            let start = i;
            let mut j = i + 1;
            while j < b.len() && is_name(b[j]) {
                j += 1;
            }
            if j == i + 1 {
                return Err((i, "'<' not followed by a tag name".into()));
            }
            let name = String::from_utf8_lossy(&b[i + 1..j]).into_owned();
            let mut attrs = Vec::new();
            let self_closing;
            loop {
                while j < b.len() && b[j].is_ascii_whitespace() {
                    j += 1;
                }
                match b.get(j) {
                    None => return Err((start, format!("unterminated tag <{name}>"))),
                    Some(b'>') => {
                        self_closing = false;
                        j += 1;
                        break;
                    }
                    Some(b'/') if b.get(j + 1) == Some(&b'>') => {
                        self_closing = true;
                        j += 2;
                        break;
                    }
                    Some(_) => {}
                }
                let k0 = j;
                while j < b.len() && is_name(b[j]) {
                    j += 1;
                }
                if j == k0 {
                    return Err((j, format!("bad attribute in <{name}>")));
                }
                let key = String::from_utf8_lossy(&b[k0..j]).into_owned();
                while j < b.len() && b[j].is_ascii_whitespace() {
                    j += 1;
                }
                if b.get(j) != Some(&b'=') {
                    return Err((j, format!("attribute {key} of <{name}> has no value")));
                }
                j += 1;
                while j < b.len() && b[j].is_ascii_whitespace() {
                    j += 1;
                }
                let q = match b.get(j) {
                    Some(&q @ (b'"' | b'\'')) => q,
                    _ => return Err((j, format!("attribute {key} of <{name}> is not quoted"))),
                };
                let v0 = j + 1;
                let v1 = b[v0..]
                    .iter()
                    .position(|&c| c == q)
                    .map(|p| p + v0)
                    .ok_or((j, format!("unterminated value of attribute {key}")))?;
                attrs.push((key, unescape(&String::from_utf8_lossy(&b[v0..v1]))));
                j = v1 + 1;
            }
            let idx = els.len();
            let mut el = Element {
                name,
                attrs,
                text: Vec::new(),
                children: Vec::new(),
                at: start,
                data_start: 0,
            };
            match stack.last() {
                Some(&top) => els[top].children.push(idx),
                None if idx > 0 => return Err((start, "a second root element".into())),
                None => {}
            }
            i = j;
            if el.name == "AppendedData" && !self_closing {
                // Raw bytes follow the first '_': stop parsing here.
                let us = b[i..]
                    .iter()
                    .position(|&c| c == b'_')
                    .ok_or((start, "AppendedData without its '_' marker".to_string()))?;
                el.data_start = i + us + 1;
                els.push(el);
                done = true;
                continue;
            }
            els.push(el);
            if !self_closing {
                stack.push(idx);
            } else if stack.is_empty() {
                done = true;
            }
        }
    }
    if els.is_empty() {
        return Err((0, "no root element".into()));
    }
    if !stack.is_empty() && !els.iter().any(|e| e.name == "AppendedData") {
        let top = *stack.last().unwrap_or(&0);
        return Err((els[top].at, format!("<{}> is never closed", els[top].name)));
    }
    Ok(Doc { els })
}
