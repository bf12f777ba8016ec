//! The XML-RPC subset ROS 1 speaks (master and slave APIs): values, method calls and
//! responses in XML, over HTTP/1.1 POST on plain TCP, client and server side.
//!
//! Only what ROS uses is parsed: `int`/`i4`, `boolean`, `string` (also untyped text),
//! `double`, `array`, `struct`, `base64` (kept as its text), `nil`, the five predefined XML
//! entities and character references. Both Python's `xmlrpc` (rosmaster, rospy) and
//! XmlRpc++ (roscpp, so Baxter's own nodes) produce and accept this.

use super::RosError;
use super::deadline::Deadline;
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Read, Write};
use std::time::Duration;

/// An XML-RPC value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `i4` / `int`.
    Int(i32),
    /// `boolean`.
    Bool(bool),
    /// `string`, or untyped text.
    Str(String),
    /// `double`.
    Double(f64),
    /// `array`.
    Array(Vec<Value>),
    /// `struct`, members in document order.
    Struct(Vec<(String, Value)>),
    /// `base64`, undecoded; `nil`.
    Other(String),
}

impl Value {
    /// A string value.
    #[must_use]
    pub fn str(s: impl Into<String>) -> Self {
        Self::Str(s.into())
    }

    /// The integer, if it is one.
    #[must_use]
    pub fn as_int(&self) -> Option<i32> {
        match self {
            Self::Int(i) => Some(*i),
            _ => None,
        }
    }

    /// The string, if it is one.
    #[must_use]
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Self::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The elements, if it is an array.
    #[must_use]
    pub fn as_array(&self) -> Option<&[Value]> {
        match self {
            Self::Array(a) => Some(a),
            _ => None,
        }
    }

    fn encode(&self, out: &mut String) {
        out.push_str("<value>");
        match self {
            Self::Int(i) => {
                let _ = write!(out, "<i4>{i}</i4>");
            }
            Self::Bool(b) => {
                let _ = write!(out, "<boolean>{}</boolean>", u8::from(*b));
            }
            Self::Str(s) => {
                out.push_str("<string>");
                escape(s, out);
                out.push_str("</string>");
            }
            Self::Double(d) => {
                let _ = write!(out, "<double>{d:?}</double>");
            }
            Self::Array(a) => {
                out.push_str("<array><data>");
                for v in a {
                    v.encode(out);
                }
                out.push_str("</data></array>");
            }
            Self::Struct(members) => {
                out.push_str("<struct>");
                for (name, v) in members {
                    out.push_str("<member><name>");
                    escape(name, out);
                    out.push_str("</name>");
                    v.encode(out);
                    out.push_str("</member>");
                }
                out.push_str("</struct>");
            }
            Self::Other(s) => {
                out.push_str("<string>");
                escape(s, out);
                out.push_str("</string>");
            }
        }
        out.push_str("</value>");
    }
}

fn escape(s: &str, out: &mut String) {
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            c => out.push(c),
        }
    }
}

/// `<methodCall>` text.
#[must_use]
pub fn encode_call(method: &str, params: &[Value]) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<methodCall><methodName>");
    escape(method, &mut out);
    out.push_str("</methodName><params>");
    for p in params {
        out.push_str("<param>");
        p.encode(&mut out);
        out.push_str("</param>");
    }
    out.push_str("</params></methodCall>\n");
    out
}

/// `<methodResponse>` text with one value.
#[must_use]
pub fn encode_response(value: &Value) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<methodResponse><params><param>");
    value.encode(&mut out);
    out.push_str("</param></params></methodResponse>\n");
    out
}

/// `<methodResponse>` text with a fault.
#[must_use]
pub fn encode_fault(code: i32, message: &str) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<methodResponse><fault>");
    Value::Struct(vec![
        ("faultCode".into(), Value::Int(code)),
        ("faultString".into(), Value::str(message)),
    ])
    .encode(&mut out);
    out.push_str("</fault></methodResponse>\n");
    out
}

/// One token of the XML subset.
#[derive(Debug, PartialEq)]
enum Token {
    Open(String),
    Close(String),
    /// `<tag/>`.
    Empty(String),
    Text(String),
}

/// Splits XML into tags and (entity-decoded) text; skips the declaration, comments and
/// attributes.
fn tokenize(xml: &str) -> Result<Vec<Token>, RosError> {
    let bad = |why: &str| RosError::XmlRpc(format!("malformed XML: {why}"));
    let mut tokens = Vec::new();
    let mut rest = xml;
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix('<') {
            if let Some(after) = after.strip_prefix("!--") {
                let end = after.find("-->").ok_or_else(|| bad("open comment"))?;
                rest = &after[end + 3..];
            } else if let Some(after) = after.strip_prefix("![CDATA[") {
                let end = after.find("]]>").ok_or_else(|| bad("open CDATA"))?;
                tokens.push(Token::Text(after[..end].to_string()));
                rest = &after[end + 3..];
            } else if after.starts_with('?') || after.starts_with('!') {
                let end = after.find('>').ok_or_else(|| bad("open declaration"))?;
                rest = &after[end + 1..];
            } else {
                let end = after.find('>').ok_or_else(|| bad("open tag"))?;
                let inner = &after[..end];
                rest = &after[end + 1..];
                let (inner, empty) = match inner.strip_suffix('/') {
                    Some(i) => (i, true),
                    None => (inner, false),
                };
                let (inner, close) = match inner.strip_prefix('/') {
                    Some(i) => (i, true),
                    None => (inner, false),
                };
                let name = inner
                    .split(|c: char| c.is_ascii_whitespace())
                    .next()
                    .unwrap_or("")
                    .to_string();
                if name.is_empty() {
                    return Err(bad("empty tag name"));
                }
                tokens.push(match (close, empty) {
                    (true, _) => Token::Close(name),
                    (false, true) => Token::Empty(name),
                    (false, false) => Token::Open(name),
                });
            }
        } else {
            let end = rest.find('<').unwrap_or(rest.len());
            let text = unescape(&rest[..end])?;
            // Adjacent text (around a CDATA section or a comment) is one text.
            if let Some(Token::Text(prev)) = tokens.last_mut() {
                prev.push_str(&text);
            } else {
                tokens.push(Token::Text(text));
            }
            rest = &rest[end..];
        }
    }
    Ok(tokens)
}

fn unescape(s: &str) -> Result<String, RosError> {
    if !s.contains('&') {
        return Ok(s.to_string());
    }
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(at) = rest.find('&') {
        out.push_str(&rest[..at]);
        let after = &rest[at + 1..];
        let end = after
            .find(';')
            .ok_or_else(|| RosError::XmlRpc(format!("unterminated entity in {s:?}")))?;
        let entity = &after[..end];
        let c = match entity {
            "lt" => '<',
            "gt" => '>',
            "amp" => '&',
            "quot" => '"',
            "apos" => '\'',
            e => {
                let code = if let Some(hex) = e.strip_prefix("#x").or(e.strip_prefix("#X")) {
                    u32::from_str_radix(hex, 16).ok()
                } else {
                    e.strip_prefix('#').and_then(|d| d.parse().ok())
                };
                code.and_then(char::from_u32)
                    .ok_or_else(|| RosError::XmlRpc(format!("unknown entity &{e};")))?
            }
        };
        out.push(c);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// A cursor over the tokens, skipping whitespace-only text between elements.
struct Parser {
    tokens: Vec<Token>,
    at: usize,
    /// Nesting of `<value>`s being parsed.
    depth: usize,
}

/// Deepest nesting of values accepted (ROS's own are 3 to 4 deep); deeper is refused,
/// not recursed into.
const MAX_DEPTH: usize = 32;

impl Parser {
    fn new(xml: &str) -> Result<Self, RosError> {
        Ok(Self {
            tokens: tokenize(xml)?,
            at: 0,
            depth: 0,
        })
    }

    fn err(&self, want: &str) -> RosError {
        RosError::XmlRpc(format!(
            "expected {want}, found {:?}",
            self.tokens.get(self.at)
        ))
    }

    fn skip_space(&mut self) {
        while let Some(Token::Text(t)) = self.tokens.get(self.at) {
            if !t.trim().is_empty() {
                break;
            }
            self.at += 1;
        }
    }

    fn peek(&mut self) -> Option<&Token> {
        self.skip_space();
        self.tokens.get(self.at)
    }

    fn open(&mut self, name: &str) -> Result<(), RosError> {
        match self.peek() {
            Some(Token::Open(n)) if n == name => {
                self.at += 1;
                Ok(())
            }
            _ => Err(self.err(&format!("<{name}>"))),
        }
    }

    fn close(&mut self, name: &str) -> Result<(), RosError> {
        match self.peek() {
            Some(Token::Close(n)) if n == name => {
                self.at += 1;
                Ok(())
            }
            _ => Err(self.err(&format!("</{name}>"))),
        }
    }

    fn is_open(&mut self, name: &str) -> bool {
        matches!(self.peek(), Some(Token::Open(n)) if n == name)
    }

    /// Text up to the closing tag `name` (which is consumed); empty if none.
    fn text_until_close(&mut self, name: &str) -> Result<String, RosError> {
        let text = match self.tokens.get(self.at) {
            Some(Token::Text(t)) => {
                let t = t.clone();
                self.at += 1;
                t
            }
            _ => String::new(),
        };
        self.close(name)?;
        Ok(text)
    }

    fn value(&mut self) -> Result<Value, RosError> {
        if self.depth >= MAX_DEPTH {
            return Err(RosError::XmlRpc(format!(
                "values nested deeper than {MAX_DEPTH}"
            )));
        }
        self.depth += 1;
        let value = self.value_inner();
        self.depth -= 1;
        value
    }

    fn value_inner(&mut self) -> Result<Value, RosError> {
        match self.peek() {
            Some(Token::Empty(n)) if n == "value" => {
                self.at += 1;
                return Ok(Value::Str(String::new()));
            }
            _ => self.open("value")?,
        }
        // Untyped: text directly in <value> (whitespace counts), or nothing.
        match self.tokens.get(self.at) {
            Some(Token::Close(n)) if n == "value" => {
                self.at += 1;
                return Ok(Value::Str(String::new()));
            }
            Some(Token::Text(t)) => {
                if let Some(Token::Close(n)) = self.tokens.get(self.at + 1)
                    && n == "value"
                {
                    let v = Value::Str(t.clone());
                    self.at += 2;
                    return Ok(v);
                }
            }
            _ => {}
        }
        let ty = match self.peek() {
            Some(Token::Open(n)) => n.clone(),
            Some(Token::Empty(n)) => {
                let n = n.clone();
                self.at += 1;
                self.close("value")?;
                return Ok(match n.as_str() {
                    "string" => Value::Str(String::new()),
                    "array" => Value::Array(Vec::new()),
                    "struct" => Value::Struct(Vec::new()),
                    _ => Value::Other(n),
                });
            }
            _ => return Err(self.err("a value type")),
        };
        self.at += 1;
        let bad = |t: &str| RosError::XmlRpc(format!("bad <{ty}> {t:?}"));
        let v = match ty.as_str() {
            "i4" | "int" | "i8" => {
                let t = self.text_until_close(&ty)?;
                Value::Int(t.trim().parse().map_err(|_| bad(&t))?)
            }
            "boolean" => {
                let t = self.text_until_close(&ty)?;
                match t.trim() {
                    "1" | "true" => Value::Bool(true),
                    "0" | "false" => Value::Bool(false),
                    _ => return Err(bad(&t)),
                }
            }
            "double" => {
                let t = self.text_until_close(&ty)?;
                Value::Double(t.trim().parse().map_err(|_| bad(&t))?)
            }
            "string" => Value::Str(self.text_until_close(&ty)?),
            "array" => {
                let mut items = Vec::new();
                match self.peek() {
                    Some(Token::Empty(n)) if n == "data" => self.at += 1,
                    _ => {
                        self.open("data")?;
                        while !matches!(self.peek(), Some(Token::Close(n)) if n == "data") {
                            items.push(self.value()?);
                        }
                        self.close("data")?;
                    }
                }
                self.close("array")?;
                Value::Array(items)
            }
            "struct" => {
                let mut members = Vec::new();
                while self.is_open("member") {
                    self.at += 1;
                    self.open("name")?;
                    let name = self.text_until_close("name")?;
                    members.push((name, self.value()?));
                    self.close("member")?;
                }
                self.close("struct")?;
                Value::Struct(members)
            }
            other => {
                let other = other.to_string();
                Value::Other(self.text_until_close(&other)?)
            }
        };
        self.close("value")?;
        Ok(v)
    }
}

/// A parsed `<methodCall>`: the method and its parameters.
///
/// # Errors
/// [`RosError::XmlRpc`] if the text is not a method call.
pub fn parse_call(xml: &str) -> Result<(String, Vec<Value>), RosError> {
    let mut p = Parser::new(xml)?;
    p.open("methodCall")?;
    p.open("methodName")?;
    let method = p.text_until_close("methodName")?.trim().to_string();
    let mut params = Vec::new();
    match p.peek() {
        Some(Token::Empty(n)) if n == "params" => p.at += 1,
        Some(Token::Open(n)) if n == "params" => {
            p.at += 1;
            while p.is_open("param") {
                p.at += 1;
                params.push(p.value()?);
                p.close("param")?;
            }
            p.close("params")?;
        }
        _ => {}
    }
    p.close("methodCall")?;
    Ok((method, params))
}

/// A parsed `<methodResponse>`: its value, or the fault as an error.
///
/// # Errors
/// [`RosError::XmlRpc`] if the text is not a response, [`RosError::Fault`] for a fault.
pub fn parse_response(xml: &str) -> Result<Value, RosError> {
    let mut p = Parser::new(xml)?;
    p.open("methodResponse")?;
    if p.is_open("fault") {
        p.at += 1;
        let fault = p.value()?;
        return Err(RosError::Fault(format!("{fault:?}")));
    }
    p.open("params")?;
    p.open("param")?;
    let v = p.value()?;
    p.close("param")?;
    p.close("params")?;
    p.close("methodResponse")?;
    Ok(v)
}

/// Reads one HTTP message (request or response) from `stream`: the start line and the
/// body (by `Content-Length`, or to the end of the stream).
///
/// # Errors
/// [`RosError::Io`] on a read failure, [`RosError::XmlRpc`] on a malformed message.
pub fn read_http(stream: &mut impl Read) -> Result<(String, String), RosError> {
    let mut reader = BufReader::new(stream);
    let start = read_line(&mut reader, "HTTP start line")?;
    let mut length = None;
    loop {
        let line = read_line(&mut reader, "HTTP header")?;
        let n = line.len();
        let line = line.trim_end();
        if n == 0 || line.is_empty() {
            break;
        }
        if let Some((key, value)) = line.split_once(':')
            && key.trim().eq_ignore_ascii_case("content-length")
        {
            length = Some(
                value
                    .trim()
                    .parse::<usize>()
                    .map_err(|_| RosError::XmlRpc(format!("bad Content-Length {value:?}")))?,
            );
        }
    }
    let mut body = Vec::new();
    match length {
        Some(n) if n > MAX_BODY => {
            return Err(RosError::XmlRpc(format!(
                "HTTP body of {n} bytes, at most {MAX_BODY} accepted"
            )));
        }
        Some(n) => {
            body.resize(n, 0);
            reader
                .read_exact(&mut body)
                .map_err(RosError::io("read HTTP body"))?;
        }
        None => {
            reader
                .by_ref()
                .take(MAX_BODY as u64 + 1)
                .read_to_end(&mut body)
                .map_err(RosError::io("read HTTP body"))?;
            if body.len() > MAX_BODY {
                return Err(RosError::XmlRpc(format!("HTTP body over {MAX_BODY} bytes")));
            }
        }
    }
    let body = String::from_utf8(body).map_err(|_| RosError::XmlRpc("body not UTF-8".into()))?;
    Ok((start.trim_end().to_string(), body))
}

/// Largest HTTP body accepted (a master's `getSystemState` of a large system is well
/// under this).
const MAX_BODY: usize = 4 << 20;
/// Longest HTTP start or header line accepted.
const MAX_LINE: usize = 8 << 10;

/// One line of at most [`MAX_LINE`] bytes, with its line end ("" at the end of the stream).
fn read_line(reader: &mut impl BufRead, what: &'static str) -> Result<String, RosError> {
    let mut line = String::new();
    reader
        .by_ref()
        .take(MAX_LINE as u64)
        .read_line(&mut line)
        .map_err(RosError::io(what))?;
    if line.len() == MAX_LINE && !line.ends_with('\n') {
        return Err(RosError::XmlRpc(format!("{what} over {MAX_LINE} bytes")));
    }
    Ok(line)
}

/// Calls `method` on the XML-RPC server at `http://host:port/` and returns its value;
/// the whole call (resolution, connection, request, answer) within `timeout`.
///
/// # Errors
/// [`RosError`]: connection, timeout, HTTP or XML-RPC failures, or a fault.
pub fn call(
    host: &str,
    port: u16,
    method: &str,
    params: &[Value],
    timeout: Duration,
) -> Result<Value, RosError> {
    call_within(host, port, method, params, &Deadline::only(timeout))
}

/// [`call`] within `deadline`, which a stop test may end sooner ([`RosError::Stopped`]).
///
/// # Errors
/// [`RosError`]: connection, timeout ("no answer within … s"), HTTP or XML-RPC failures,
/// a fault, or a stop.
pub fn call_within(
    host: &str,
    port: u16,
    method: &str,
    params: &[Value],
    deadline: &Deadline<'_>,
) -> Result<Value, RosError> {
    let what = format!("XML-RPC {method} on http://{host}:{port}/");
    let exchange = || -> Result<(String, String), RosError> {
        let addr = deadline
            .resolve(host, port)
            .map_err(RosError::io(format!("resolve {host}")))?;
        let stream = deadline
            .connect(&addr)
            .map_err(RosError::io(what.clone()))?;
        let mut bounded = deadline.on(&stream);
        let body = encode_call(method, params);
        let request = format!(
            "POST / HTTP/1.1\r\nHost: {host}:{port}\r\nUser-Agent: rac-ros\r\nContent-Type: text/xml\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        );
        bounded
            .write_all(request.as_bytes())
            .map_err(RosError::io(what.clone()))?;
        read_http(&mut bounded).map_err(|e| match e {
            RosError::Io { what: part, source } => RosError::Io {
                what: format!("{what}: {part}"),
                source,
            },
            other => other,
        })
    };
    let (status, body) = exchange().map_err(|e| {
        if deadline.stopped() {
            RosError::Stopped { what: what.clone() }
        } else {
            e
        }
    })?;
    if status.split_whitespace().nth(1).is_none_or(|c| c != "200") {
        return Err(RosError::XmlRpc(format!("{what}: HTTP status {status:?}")));
    }
    parse_response(&body)
}

/// Writes an HTTP 200 response carrying `xml`.
///
/// # Errors
/// [`RosError::Io`] if the write fails.
pub fn write_http_response(stream: &mut impl Write, xml: &str) -> Result<(), RosError> {
    let response = format!(
        "HTTP/1.1 200 OK\r\nServer: rac-ros\r\nContent-Type: text/xml\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{xml}",
        xml.len()
    );
    stream
        .write_all(response.as_bytes())
        .and_then(|()| stream.flush())
        .map_err(RosError::io("write XML-RPC response"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calls_and_responses_round_trip() {
        let params = vec![
            Value::str("/caller <&> \"x\""),
            Value::Int(-3),
            Value::Bool(true),
            Value::Double(0.25),
            Value::Array(vec![
                Value::Array(vec![Value::str("TCPROS")]),
                Value::str(""),
            ]),
            Value::Struct(vec![("a".into(), Value::Int(1))]),
        ];
        let (method, back) = parse_call(&encode_call("requestTopic", &params)).unwrap();
        assert_eq!(method, "requestTopic");
        assert_eq!(back, params);
        let v = Value::Array(vec![Value::Int(1), Value::str("ok"), Value::Array(vec![])]);
        assert_eq!(parse_response(&encode_response(&v)).unwrap(), v);
        assert!(matches!(
            parse_response(&encode_fault(-1, "no")),
            Err(RosError::Fault(_))
        ));
    }

    #[test]
    fn python_and_xmlrpcpp_styles_parse() {
        // As Python's xmlrpc.client writes a rosmaster answer (typed, indented).
        let python = "<?xml version='1.0'?>\n<methodResponse>\n<params>\n<param>\n<value><array><data>\n<value><int>1</int></value>\n<value><string>Subscribed to [/robot/joint_states]</string></value>\n<value><array><data>\n<value><string>http://127.0.0.1:40001/</string></value>\n</data></array></value>\n</data></array></value>\n</param>\n</params>\n</methodResponse>\n";
        let v = parse_response(python).unwrap();
        let a = v.as_array().unwrap();
        assert_eq!(a[0], Value::Int(1));
        assert_eq!(
            a[2].as_array().unwrap()[0].as_str(),
            Some("http://127.0.0.1:40001/")
        );
        // As XmlRpc++ (roscpp) writes requestTopic's answer: untyped strings, i4.
        let cpp = "<?xml version=\"1.0\"?>\r\n<methodResponse><params><param>\r\n\t<value><array><data><value><i4>1</i4></value><value></value><value><array><data><value>TCPROS</value><value>baxter.local</value><value><i4>51234</i4></value></data></array></value></data></array></value>\r\n</param></params></methodResponse>\r\n";
        let v = parse_response(cpp).unwrap();
        let a = v.as_array().unwrap();
        assert_eq!(a[1], Value::str(""));
        let proto = a[2].as_array().unwrap();
        assert_eq!(proto[0].as_str(), Some("TCPROS"));
        assert_eq!(proto[2].as_int(), Some(51234));
        // Entities, untyped whitespace-significant text, empty elements.
        let call = "<methodCall><methodName>x</methodName><params><param><value> a &amp;&#60;&#x3e; </value></param><param><value><string/></value></param><param><value><array><data/></array></value></param></params></methodCall>";
        let (_, p) = parse_call(call).unwrap();
        assert_eq!(
            p,
            vec![Value::str(" a &<> "), Value::str(""), Value::Array(vec![])]
        );
    }

    #[test]
    fn malformed_input_is_an_error_not_a_panic() {
        for bad in [
            "",
            "<methodResponse>",
            "<methodResponse><params><param><value><i4>x</i4></value>",
            "<a &bogus;>",
            "<methodCall><methodName>m</methodName><params><param><value>&unknown;</value></param></params></methodCall>",
        ] {
            assert!(
                parse_response(bad).is_err() && parse_call(bad).is_err(),
                "{bad}"
            );
        }
    }

    #[test]
    fn hostile_sizes_are_refused_not_allocated_or_recursed() {
        // Nesting: 10 000 arrays deep (a stack overflow if recursed into).
        let deep = format!(
            "<methodResponse><params><param>{}{}</param></params></methodResponse>",
            "<value><array><data>".repeat(10_000),
            "</data></array></value>".repeat(10_000)
        );
        let err = parse_response(&deep).unwrap_err().to_string();
        assert!(err.contains("nested deeper than 32"), "{err}");
        // ROS-sized nesting still parses.
        let nested = "<methodResponse><params><param><value><array><data><value><array><data><value><i4>1</i4></value></data></array></value></data></array></value></param></params></methodResponse>";
        assert!(parse_response(nested).is_ok());

        // A terabyte Content-Length, a header line without end, a body without length.
        let huge = b"HTTP/1.1 200 OK\r\nContent-Length: 1000000000000\r\n\r\n".to_vec();
        let err = read_http(&mut huge.as_slice()).unwrap_err().to_string();
        assert!(err.contains("at most 4194304"), "{err}");
        let long_header = [b"POST / HTTP/1.1\r\nX: ".as_slice(), &[b'a'; 10_000]].concat();
        let err = read_http(&mut long_header.as_slice())
            .unwrap_err()
            .to_string();
        assert!(err.contains("HTTP header over 8192 bytes"), "{err}");
        let endless = [
            b"HTTP/1.1 200 OK\r\n\r\n".as_slice(),
            &vec![b'x'; (4 << 20) + 1],
        ]
        .concat();
        let err = read_http(&mut endless.as_slice()).unwrap_err().to_string();
        assert!(err.contains("HTTP body over 4194304 bytes"), "{err}");
        // A normal exchange still reads.
        let ok = b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\n\r\nhi".to_vec();
        assert_eq!(
            read_http(&mut ok.as_slice()).unwrap(),
            ("HTTP/1.1 200 OK".to_string(), "hi".to_string())
        );
    }
}
