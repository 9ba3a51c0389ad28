//! A read-only Zarr store over plain HTTP (ureq, no TLS): each key a GET below the base address,
//! byte ranges as `Range` requests (a server that ignores them sends the whole value, which is
//! cut here), 404 as "no such key". Every request has a deadline, so a server that stalls or
//! drops the connection gives an error, never a hang.

use std::time::Duration;

use zarrs::storage::byte_range::{ByteRange, ByteRangeIterator};
use zarrs::storage::{
    Bytes, MaybeBytes, MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey,
};

/// How long one request may take, connection included.
const DEADLINE: Duration = Duration::from_secs(20);
/// The largest value read (a chunk or shard).
const MAX_VALUE: u64 = 2 << 30;

pub struct HttpStore {
    base: String,
    agent: ureq::Agent,
}

impl HttpStore {
    pub fn new(url: &str) -> Result<Self, String> {
        if url.to_ascii_lowercase().starts_with("https://") {
            return Err(format!(
                "{url}: https is not supported (this build reads plain http:// stores); \
                 serve the store over http or copy it to disk"
            ));
        }
        let base = url.trim_end_matches('/').to_owned();
        let config = ureq::Agent::config_builder()
            .timeout_global(Some(DEADLINE))
            .http_status_as_error(false)
            .build();
        Ok(Self {
            base,
            agent: config.into(),
        })
    }

    fn url(&self, key: &StoreKey) -> String {
        format!("{}/{}", self.base, key.as_str())
    }

    /// GET the value (or one range of it); `None` on 404.
    fn fetch(
        &self,
        key: &StoreKey,
        range: Option<&ByteRange>,
    ) -> Result<Option<Vec<u8>>, StorageError> {
        let url = self.url(key);
        let mut req = self.agent.get(&url);
        if let Some(r) = range {
            let h = match r {
                ByteRange::FromStart(o, Some(n)) if *n > 0 => format!("bytes={o}-{}", o + n - 1),
                ByteRange::FromStart(o, _) => format!("bytes={o}-"),
                ByteRange::Suffix(n) => format!("bytes=-{n}"),
            };
            req = req.header("Range", &h);
        }
        let mut resp = req
            .call()
            .map_err(|e| StorageError::Other(format!("GET {url}: {e}")))?;
        let status = resp.status().as_u16();
        if status == 404 {
            return Ok(None);
        }
        if !(200..300).contains(&status) {
            return Err(StorageError::Other(format!("GET {url}: HTTP {status}")));
        }
        let body = resp
            .body_mut()
            .with_config()
            .limit(MAX_VALUE)
            .read_to_vec()
            .map_err(|e| StorageError::Other(format!("GET {url}: {e}")))?;
        match (range, status) {
            // The server sent the whole value: cut the range here.
            (Some(r), 200) => {
                let len = body.len() as u64;
                let (start, end) = match r {
                    ByteRange::FromStart(o, n) => (*o, n.map_or(len, |n| o + n)),
                    ByteRange::Suffix(n) => (len.saturating_sub(*n), len),
                };
                if end > len || start > end {
                    return Err(StorageError::Other(format!(
                        "GET {url}: bytes {start}..{end} asked of a {len}-byte value"
                    )));
                }
                Ok(Some(body[start as usize..end as usize].to_vec()))
            }
            _ => Ok(Some(body)),
        }
    }
}

impl ReadableStorageTraits for HttpStore {
    fn get(&self, key: &StoreKey) -> Result<MaybeBytes, StorageError> {
        Ok(self.fetch(key, None)?.map(Bytes::from))
    }

    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        let mut out = Vec::new();
        for r in byte_ranges {
            match self.fetch(key, Some(&r))? {
                Some(b) => out.push(Ok(Bytes::from(b))),
                None => return Ok(None),
            }
        }
        Ok(Some(Box::new(out.into_iter())))
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        let url = self.url(key);
        let resp = self
            .agent
            .head(&url)
            .call()
            .map_err(|e| StorageError::Other(format!("HEAD {url}: {e}")))?;
        match resp.status().as_u16() {
            404 => Ok(None),
            s if (200..300).contains(&s) => Ok(Some(
                resp.headers()
                    .get("content-length")
                    .and_then(|v| v.to_str().ok())
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0),
            )),
            s => Err(StorageError::Other(format!("HEAD {url}: HTTP {s}"))),
        }
    }

    fn supports_get_partial(&self) -> bool {
        true
    }
}
