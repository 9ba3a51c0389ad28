//! A minimal HTTP/1.1 file server on 127.0.0.1 for the tests that read stores over HTTP, and the
//! ways it can misbehave.

use std::path::PathBuf;

/// How the test's HTTP server misbehaves.
#[derive(Clone, Copy, PartialEq)]
pub enum Serve {
    /// Files as they are, with `Range` requests answered 206.
    Files,
    /// Metadata served, the connection closed without a reply on every chunk.
    DropChunks,
    /// Chunks announced at full length, half sent, then the connection closed.
    TruncateChunks,
    /// Like `DropChunks` for the levels' chunks only (`chunk_ranges` served).
    DropVoxelChunks,
}

/// A minimal HTTP/1.1 file server on 127.0.0.1 (a free port), serving `root` until the test ends.
pub fn serve(root: PathBuf, mode: Serve) -> String {
    use std::io::{BufRead, BufReader, Write};
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let addr = listener.local_addr().expect("addr");
    std::thread::spawn(move || {
        for conn in listener.incoming() {
            let Ok(mut conn) = conn else { continue };
            let root = root.clone();
            std::thread::spawn(move || {
                let mut reader = BufReader::new(conn.try_clone().expect("clone"));
                let mut line = String::new();
                if reader.read_line(&mut line).is_err() {
                    return;
                }
                let mut parts = line.split_whitespace();
                let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or("/"));
                let mut range = None;
                loop {
                    let mut h = String::new();
                    if reader.read_line(&mut h).is_err() || h.trim().is_empty() {
                        break;
                    }
                    if let Some(v) = h.to_ascii_lowercase().strip_prefix("range: bytes=") {
                        range = Some(v.trim().to_owned());
                    }
                }
                let file = root.join(target.trim_start_matches('/'));
                let is_chunk = target.contains("/c/") && !target.ends_with("zarr.json");
                let Ok(body) = std::fs::read(&file)
                    .map_err(|_| ())
                    .and_then(|b| if file.is_file() { Ok(b) } else { Err(()) })
                else {
                    let _ = conn.write_all(
                        b"HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\nConnection: close\r\n\r\n",
                    );
                    return;
                };
                let voxels = is_chunk && !target.contains("chunk_ranges");
                if (is_chunk && mode == Serve::DropChunks)
                    || (voxels && mode == Serve::DropVoxelChunks)
                {
                    return; // closed without a reply
                }
                let len = body.len();
                let (status, part) = match range.as_deref().and_then(|r| r.split_once('-')) {
                    Some((a, b)) => {
                        let (start, end) = if a.is_empty() {
                            (len - b.parse::<usize>().unwrap_or(0).min(len), len)
                        } else {
                            let s = a.parse::<usize>().unwrap_or(0).min(len);
                            (s, b.parse::<usize>().map_or(len, |e| (e + 1).min(len)))
                        };
                        ("206 Partial Content", &body[start..end])
                    }
                    None => ("200 OK", &body[..]),
                };
                let head = format!(
                    "HTTP/1.1 {status}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n",
                    part.len()
                );
                let _ = conn.write_all(head.as_bytes());
                if method == "HEAD" {
                    return;
                }
                if is_chunk && mode == Serve::TruncateChunks {
                    let _ = conn.write_all(&part[..part.len() / 2]);
                    return;
                }
                let _ = conn.write_all(part);
            });
        }
    });
    format!("http://{addr}")
}
