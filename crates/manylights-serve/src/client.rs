//! A small blocking HTTP/1.1 client for the service's API, on `std` alone: what the tests,
//! the load benchmark and scripts without an HTTP library use. One connection per request
//! (`Connection: close`), so a request's latency includes its connect, as a new client's
//! would.

use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::time::Duration;

/// The service at `addr` (`HOST:PORT`), with an optional bearer token.
#[derive(Clone, Debug)]
pub struct Client {
    pub addr: String,
    pub token: Option<String>,
    /// How long a response may take (default 120 s).
    pub timeout: Duration,
}

/// A response: status, the header block as text, the (de-chunked) body.
#[derive(Debug)]
pub struct Response {
    pub status: u16,
    pub headers: String,
    pub body: Vec<u8>,
}

impl Response {
    /// The body as JSON (`Null` when it is not JSON).
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).unwrap_or(serde_json::Value::Null)
    }

    /// The `error` field of a JSON error body ("" when there is none).
    pub fn error(&self) -> String {
        self.json()["error"].as_str().unwrap_or("").to_string()
    }
}

fn invalid(msg: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, msg.to_string())
}

/// The payload of a `Transfer-Encoding: chunked` body.
fn dechunk(mut b: &[u8]) -> io::Result<Vec<u8>> {
    let mut out = Vec::new();
    loop {
        let nl = b
            .windows(2)
            .position(|w| w == b"\r\n")
            .ok_or_else(|| invalid("a chunk without its size line"))?;
        let size_text = std::str::from_utf8(&b[..nl]).map_err(|_| invalid("a chunk size"))?;
        let size = usize::from_str_radix(size_text.split(';').next().unwrap_or("").trim(), 16)
            .map_err(|_| invalid("a chunk size"))?;
        if size == 0 {
            return Ok(out);
        }
        let data = b
            .get(nl + 2..nl + 2 + size)
            .ok_or_else(|| invalid("a chunk shorter than its size"))?;
        out.extend_from_slice(data);
        b = b.get(nl + 2 + size + 2..).unwrap_or(&[]);
    }
}

/// A `multipart/form-data` body of `files` (each a `file` field) and text `fields`, with its
/// content type.
pub fn multipart(files: &[(&str, &[u8])], fields: &[(&str, &str)]) -> (String, Vec<u8>) {
    let boundary = "----manylights-client-boundary-7c1f";
    let mut body = Vec::new();
    for (name, bytes) in files {
        body.extend_from_slice(format!("--{boundary}\r\nContent-Disposition: form-data; name=\"file\"; filename=\"{name}\"\r\nContent-Type: application/octet-stream\r\n\r\n").as_bytes());
        body.extend_from_slice(bytes);
        body.extend_from_slice(b"\r\n");
    }
    for (k, v) in fields {
        body.extend_from_slice(
            format!("--{boundary}\r\nContent-Disposition: form-data; name=\"{k}\"\r\n\r\n{v}\r\n")
                .as_bytes(),
        );
    }
    body.extend_from_slice(format!("--{boundary}--\r\n").as_bytes());
    (format!("multipart/form-data; boundary={boundary}"), body)
}

impl Client {
    pub fn new(addr: &str, token: Option<&str>) -> Client {
        Client {
            addr: addr.to_string(),
            token: token.map(str::to_string),
            timeout: Duration::from_secs(120),
        }
    }

    /// This client with another token (or none).
    pub fn with_token(&self, token: Option<&str>) -> Client {
        Client {
            token: token.map(str::to_string),
            ..self.clone()
        }
    }

    /// One request; `headers` are added to Host, Connection, Content-Length and the token.
    pub fn request(
        &self,
        method: &str,
        path: &str,
        headers: &[(&str, &str)],
        body: &[u8],
    ) -> io::Result<Response> {
        let mut s = TcpStream::connect(&self.addr)?;
        s.set_read_timeout(Some(self.timeout))?;
        s.set_nodelay(true)?;
        let mut req = format!(
            "{method} {path} HTTP/1.1\r\nHost: {}\r\nConnection: close\r\nContent-Length: {}\r\n",
            self.addr,
            body.len()
        );
        if let Some(t) = &self.token {
            req += &format!("Authorization: Bearer {t}\r\n");
        }
        for (k, v) in headers {
            req += &format!("{k}: {v}\r\n");
        }
        req += "\r\n";
        s.write_all(req.as_bytes())?;
        // a server that refuses a large body early may close before reading all of it
        if let Err(e) = s.write_all(body) {
            if e.kind() != io::ErrorKind::BrokenPipe && e.kind() != io::ErrorKind::ConnectionReset {
                return Err(e);
            }
        }
        let mut raw = Vec::new();
        if let Err(e) = s.read_to_end(&mut raw) {
            if raw.is_empty() {
                return Err(e);
            }
        }
        let split = raw
            .windows(4)
            .position(|w| w == b"\r\n\r\n")
            .ok_or_else(|| invalid("no HTTP response"))?;
        let headers = String::from_utf8_lossy(&raw[..split]).to_string();
        let status = headers
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| invalid("no status in the response"))?;
        let mut body = raw[split + 4..].to_vec();
        if headers
            .to_ascii_lowercase()
            .contains("transfer-encoding: chunked")
        {
            body = dechunk(&body)?;
        }
        Ok(Response {
            status,
            headers,
            body,
        })
    }

    pub fn get(&self, path: &str) -> io::Result<Response> {
        self.request("GET", path, &[], b"")
    }

    pub fn post_json(&self, path: &str, body: &serde_json::Value) -> io::Result<Response> {
        self.request(
            "POST",
            path,
            &[("Content-Type", "application/json")],
            body.to_string().as_bytes(),
        )
    }

    /// `POST /api/scenes` with `files` and text `fields` (`name`, `main`).
    pub fn upload(&self, files: &[(&str, &[u8])], fields: &[(&str, &str)]) -> io::Result<Response> {
        let (ct, body) = multipart(files, fields);
        self.request("POST", "/api/scenes", &[("Content-Type", &ct)], &body)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunked_bodies_are_joined_and_broken_ones_refused() {
        assert_eq!(
            dechunk(b"5\r\nhello\r\n6;x=1\r\n world\r\n0\r\n\r\n").unwrap(),
            b"hello world"
        );
        assert!(dechunk(b"zz\r\nhello").is_err());
        assert!(dechunk(b"9\r\nhello\r\n").is_err());
    }
}
