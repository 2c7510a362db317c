//! `uvu view`: a local web page that plays the motions of a dataset or a file, served on
//! 127.0.0.1 by a small HTTP/1.1 server (GET only, one thread per connection, every
//! response closes its connection).
//!
//! No file is served by its path: the page (`index.html`, `app.js`, compiled into the
//! binary, plain WebGL, nothing fetched from elsewhere) and JSON answers computed from the
//! source are all there is; any other path is a 404, `..` and absolute paths included.
//!
//! - `GET /api/info`: [`Info`];
//! - `GET /api/clips?q=WORDS&source=..&subset=..&species=..&split=..&kind=original|augmented&offset=N&limit=N`:
//!   a [`Page`] of [`Entry`];
//! - `GET /api/rejects?q=WORDS&offset=N&limit=N`: a page of rejects;
//! - `GET /api/figure?id=ID&show=clip|raw|source|model:NAME|transfer:NAME:TARGET`: a
//!   [`crate::look::Figure`].

mod source;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::Arc;
use std::time::Duration;

pub use source::{Entry, Info, Page, Query, Source};

const PAGE: &str = include_str!("index.html");
const SCRIPT: &str = include_str!("app.js");

/// Binds 127.0.0.1 at `port` (0: a free one).
pub fn bind(port: u16) -> std::io::Result<TcpListener> {
    TcpListener::bind(("127.0.0.1", port))
}

/// Answers requests on `listener` until the process ends.
pub fn serve(listener: &TcpListener, source: Source) {
    let source = Arc::new(source);
    for stream in listener.incoming().flatten() {
        let source = Arc::clone(&source);
        std::thread::spawn(move || {
            // A client that hangs up mid-answer is its own business.
            let _ = handle(stream, &source);
        });
    }
}

/// One answer: status, content type, body.
struct Response {
    status: u16,
    kind: &'static str,
    body: Vec<u8>,
}

impl Response {
    fn json(value: &impl serde::Serialize) -> Response {
        match serde_json::to_vec(value) {
            Ok(body) => Response {
                status: 200,
                kind: "application/json",
                body,
            },
            Err(e) => Response::error(500, &e.to_string()),
        }
    }

    fn error(status: u16, message: &str) -> Response {
        let body = serde_json::to_vec(&serde_json::json!({ "error": message })).unwrap_or_default();
        Response {
            status,
            kind: "application/json",
            body,
        }
    }
}

fn handle(stream: TcpStream, source: &Source) -> std::io::Result<()> {
    stream.set_read_timeout(Some(Duration::from_secs(10)))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut request_line = String::new();
    reader.read_line(&mut request_line)?;
    // The headers: read and dropped (a GET has no body), at most 100 lines.
    for _ in 0..100 {
        let mut line = String::new();
        if reader.read_line(&mut line)? == 0 || line.trim().is_empty() {
            break;
        }
    }
    let mut parts = request_line.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let response = if method == "GET" || method == "HEAD" {
        route(target, source)
    } else {
        Response::error(405, "only GET")
    };
    let reason = match response.status {
        200 => "OK",
        400 => "Bad Request",
        404 => "Not Found",
        405 => "Method Not Allowed",
        _ => "Internal Server Error",
    };
    let mut out = std::io::BufWriter::new(stream);
    write!(
        out,
        "HTTP/1.1 {} {reason}\r\nContent-Type: {}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\nConnection: close\r\n\r\n",
        response.status,
        response.kind,
        response.body.len()
    )?;
    if method != "HEAD" {
        out.write_all(&response.body)?;
    }
    out.flush()
}

/// The answer to `GET target`.
fn route(target: &str, source: &Source) -> Response {
    let (path, query) = target.split_once('?').unwrap_or((target, ""));
    let params = parse_query(query);
    let param = |k: &str| params.get(k).map_or("", String::as_str);
    match path {
        "/" | "/index.html" => Response {
            status: 200,
            kind: "text/html; charset=utf-8",
            body: PAGE.as_bytes().to_vec(),
        },
        "/app.js" => Response {
            status: 200,
            kind: "text/javascript; charset=utf-8",
            body: SCRIPT.as_bytes().to_vec(),
        },
        "/api/info" => Response::json(&source.info()),
        "/api/clips" | "/api/rejects" => {
            let number = |k: &str, default: usize| param(k).parse().unwrap_or(default);
            let facets = ["source", "subset", "species", "split"]
                .into_iter()
                .filter(|k| !param(k).is_empty())
                .map(|k| (k.to_string(), param(k).to_string()))
                .collect();
            let q = Query {
                text: param("q").to_string(),
                facets,
                kind: param("kind").to_string(),
                offset: number("offset", 0),
                limit: number("limit", 100).min(1000),
            };
            if path == "/api/clips" {
                Response::json(&source.clips(&q))
            } else {
                Response::json(&source.rejects(&q))
            }
        }
        "/api/figure" => match source.figure(
            param("id"),
            params.get("show").map_or("clip", String::as_str),
        ) {
            Ok(figure) => Response::json(&figure),
            Err(e) => Response::error(404, &e.to_string()),
        },
        _ => Response::error(404, "not found"),
    }
}

/// `a=1&b=x+y%21` as a map (later keys win), `+` as a space, `%XX` decoded.
fn parse_query(query: &str) -> BTreeMap<String, String> {
    query
        .split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            (percent_decode(k), percent_decode(v))
        })
        .collect()
}

fn percent_decode(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = |b: u8| (b as char).to_digit(16);
        match bytes[i] {
            b'+' => out.push(b' '),
            b'%' if i + 2 < bytes.len() => match (hex(bytes[i + 1]), hex(bytes[i + 2])) {
                (Some(h), Some(l)) => {
                    out.push((h * 16 + l) as u8);
                    i += 2;
                }
                _ => out.push(b'%'),
            },
            b => out.push(b),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queries_decode() {
        let q = parse_query("id=bvh%2Fcmu_02_01_walk%230&q=a+dog&show=model:nec&x");
        assert_eq!(q["id"], "bvh/cmu_02_01_walk#0");
        assert_eq!(q["q"], "a dog");
        assert_eq!(q["show"], "model:nec");
        assert_eq!(q["x"], "");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%4"), "%4");
        assert_eq!(percent_decode("%zz"), "%zz");
    }
}
