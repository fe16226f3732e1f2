//! The S3-compatible store: job records and results in one bucket, so every replica of the
//! service answers for every job (AWS S3, MinIO, Ceph RGW, s3s, …, through `object_store`).
//!
//! Addressing: the store URL `s3://BUCKET[/PREFIX]` puts key `jobs/x.json` at object
//! `PREFIX/jobs/x.json`, so one bucket can hold several deployments side by side.
//! Configuration beyond the URL is the standard AWS environment, read by `object_store`:
//! `AWS_ACCESS_KEY_ID`, `AWS_SECRET_ACCESS_KEY`, `AWS_SESSION_TOKEN`, `AWS_REGION`,
//! `AWS_ENDPOINT_URL` (any non-AWS server), `AWS_ALLOW_HTTP=true` (a plain-HTTP endpoint),
//! `AWS_VIRTUAL_HOSTED_STYLE_REQUEST`, or the pod's web identity / instance role — so a
//! Kubernetes Secret configures it and no credential ever appears on a command line.
//!
//! Atomicity: one PUT replaces an object whole, so readers see the old value or the new one.

use std::sync::Arc;
use std::time::Duration;

use async_trait::async_trait;
use bytes::Bytes;
use object_store::aws::{AmazonS3Builder, AmazonS3ConfigKey};
use object_store::path::Path;
use object_store::{BackoffConfig, ClientConfigKey, ObjectStore, PutPayload, RetryConfig};

use super::{Store, StoreError, StoreKey};

/// URL scheme of this store.
pub const SCHEME: &str = "s3://";

/// Longest one S3 request may take (humantime). Results are a few MB, so a slower answer means
/// the endpoint is in trouble, and the HTTP request waiting on it should fail rather than hang.
const REQUEST_TIMEOUT: &str = "10s";
/// Longest a TCP + TLS connect to the endpoint may take (humantime).
const CONNECT_TIMEOUT: &str = "5s";
/// Retries of a failed request (5xx, connection errors), with exponential backoff from 100 ms…
const MAX_RETRIES: usize = 3;
/// …and never past this long after the first try: `object_store`'s default (3 min) would hold
/// an HTTP client far beyond its own timeout.
const RETRY_TIMEOUT: Duration = Duration::from_secs(15);

/// Objects under `prefix` of one bucket.
#[derive(Debug)]
pub struct S3Store {
    objects: Arc<dyn ObjectStore>,
    /// Object-name prefix of every key (no leading or trailing `/`); empty = the bucket root.
    prefix: String,
    /// The store URL, for error messages (it holds no secret).
    url: String,
}

/// Bucket and prefix of a store URL `s3://BUCKET[/PREFIX]`.
fn parse_url(url: &str) -> Result<(String, String), StoreError> {
    let invalid = |why: &str| StoreError::Backend(format!("invalid S3 store URL `{url}`: {why}"));
    let rest = url.strip_prefix(SCHEME).ok_or_else(|| invalid("expected s3://BUCKET[/PREFIX]"))?;
    let (bucket, prefix) = rest.split_once('/').unwrap_or((rest, ""));
    let bucket_ok = (3..=63).contains(&bucket.len())
        && bucket.bytes().all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'.');
    if !bucket_ok {
        return Err(invalid("the bucket name must be 3–63 characters of a–z, 0–9, '-' and '.'"));
    }
    let prefix = prefix.trim_end_matches('/');
    if !prefix.is_empty() {
        StoreKey::new(prefix).map_err(|_| invalid("the prefix must be /-separated segments of A–Z a–z 0–9 . _ -"))?;
    }
    Ok((bucket.to_owned(), prefix.to_owned()))
}

impl S3Store {
    /// Connects to the bucket of `url` (`s3://BUCKET[/PREFIX]`) with the AWS environment
    /// described in the module docs, and lists the prefix once, so a wrong endpoint, bucket or
    /// credential fails the server's start instead of its first job.
    pub async fn open(url: &str) -> Result<Self, StoreError> {
        Self::open_with(AmazonS3Builder::from_env(), url).await
    }

    async fn open_with(builder: AmazonS3Builder, url: &str) -> Result<Self, StoreError> {
        let (bucket, prefix) = parse_url(url)?;
        let retry =
            RetryConfig { backoff: BackoffConfig::default(), max_retries: MAX_RETRIES, retry_timeout: RETRY_TIMEOUT };
        let objects = builder
            .with_bucket_name(bucket)
            .with_config(AmazonS3ConfigKey::Client(ClientConfigKey::Timeout), REQUEST_TIMEOUT)
            .with_config(AmazonS3ConfigKey::Client(ClientConfigKey::ConnectTimeout), CONNECT_TIMEOUT)
            .with_retry(retry)
            .build()
            .map_err(|e| StoreError::Backend(format!("configuring the S3 store `{url}`: {e}")))?;
        let store = Self::with_objects(Arc::new(objects), prefix, url);
        let root = store.prefix_path();
        store
            .objects
            .list_with_delimiter(root.as_ref())
            .await
            .map_err(|e| StoreError::Backend(format!("the S3 store `{url}` is not usable: {e}")))?;
        Ok(store)
    }

    /// A store over any `object_store` backend (the tests use an in-memory one).
    fn with_objects(objects: Arc<dyn ObjectStore>, prefix: String, url: &str) -> Self {
        Self { objects, prefix, url: url.to_owned() }
    }

    fn prefix_path(&self) -> Option<Path> {
        (!self.prefix.is_empty()).then(|| Path::from(self.prefix.as_str()))
    }

    /// The object name of `key`. Keys are already safe path segments, so no escaping happens.
    fn object_path(&self, key: &StoreKey) -> Path {
        if self.prefix.is_empty() {
            Path::from(key.as_str())
        } else {
            Path::from(format!("{}/{}", self.prefix, key.as_str()))
        }
    }

    /// The key of an object name under the prefix; `None` for names this store did not write.
    fn key_of(&self, path: &Path) -> Option<StoreKey> {
        let name = path.as_ref();
        let relative =
            if self.prefix.is_empty() { name } else { name.strip_prefix(self.prefix.as_str())?.strip_prefix('/')? };
        StoreKey::new(relative).ok()
    }

    fn backend_error(&self, key: &StoreKey, error: object_store::Error) -> StoreError {
        StoreError::Backend(format!("S3 store `{}`, key `{key}`: {error}", self.url))
    }
}

#[async_trait]
impl Store for S3Store {
    async fn get_capped(&self, key: &StoreKey, limit_bytes: u64) -> Result<Option<Bytes>, StoreError> {
        let found = match self.objects.get(&self.object_path(key)).await {
            Ok(found) => found,
            Err(object_store::Error::NotFound { .. }) => return Ok(None),
            Err(e) => return Err(self.backend_error(key, e)),
        };
        // The size comes with the response headers: a large object's body is never read.
        if found.meta.size > limit_bytes {
            return Err(StoreError::TooLarge { key: key.to_string(), limit_bytes });
        }
        found.bytes().await.map(Some).map_err(|e| self.backend_error(key, e))
    }

    async fn put(&self, key: &StoreKey, value: Bytes) -> Result<(), StoreError> {
        self.objects
            .put(&self.object_path(key), PutPayload::from(value))
            .await
            .map(|_| ())
            .map_err(|e| self.backend_error(key, e))
    }

    /// Objects and sub-folders directly under `prefix`, like a directory listing.
    async fn list(&self, prefix: &StoreKey) -> Result<Vec<StoreKey>, StoreError> {
        let listing = self
            .objects
            .list_with_delimiter(Some(&self.object_path(prefix)))
            .await
            .map_err(|e| self.backend_error(prefix, e))?;
        let objects = listing.objects.iter().map(|meta| &meta.location);
        Ok(objects.chain(&listing.common_prefixes).filter_map(|path| self.key_of(path)).collect())
    }

    /// One small PUT of an object outside every folder the service lists (replicas share it).
    async fn probe(&self) -> Result<(), StoreError> {
        let key = StoreKey::new(".write-probe")?;
        self.put(&key, Bytes::from_static(b"ok")).await
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use object_store::memory::InMemory;

    fn key(s: &str) -> StoreKey {
        StoreKey::new(s).unwrap()
    }

    fn in_memory(prefix: &str) -> (S3Store, Arc<InMemory>) {
        let objects = Arc::new(InMemory::new());
        (S3Store::with_objects(objects.clone(), prefix.into(), "s3://test-bucket"), objects)
    }

    async fn sorted_list(store: &S3Store, prefix: &str) -> Vec<String> {
        let mut keys: Vec<String> = store.list(&key(prefix)).await.unwrap().iter().map(|k| k.to_string()).collect();
        keys.sort();
        keys
    }

    #[test]
    fn store_urls_name_a_bucket_and_an_optional_prefix() {
        assert_eq!(parse_url("s3://results").unwrap(), ("results".into(), String::new()));
        assert_eq!(parse_url("s3://results/").unwrap(), ("results".into(), String::new()));
        assert_eq!(parse_url("s3://my.bucket-1/prod/eu/").unwrap(), ("my.bucket-1".into(), "prod/eu".into()));
        for bad in [
            "results",
            "http://results",
            "s3://",
            "s3://ab",
            "s3://Upper",
            "s3://b_b/x",
            "s3://bkt/../x",
            "s3://bkt//x",
            "s3://bkt/a b",
        ] {
            assert!(parse_url(bad).is_err(), "{bad} accepted");
        }
    }

    #[tokio::test]
    async fn values_round_trip_under_the_prefix_and_missing_keys_are_none() {
        let (store, objects) = in_memory("deploy/a");
        assert_eq!(store.get(&key("jobs/1.json")).await.unwrap(), None);
        store.put(&key("jobs/1.json"), Bytes::from_static(b"one")).await.unwrap();
        store.put(&key("jobs/1.json"), Bytes::from_static(b"two")).await.unwrap();
        assert_eq!(store.get(&key("jobs/1.json")).await.unwrap().unwrap(), "two");
        // The object really is under the prefix, where another replica with the same URL looks.
        let raw = objects.get(&Path::from("deploy/a/jobs/1.json")).await.unwrap().bytes().await.unwrap();
        assert_eq!(raw, "two");
        let error = store.get_capped(&key("jobs/1.json"), 2).await.unwrap_err();
        assert!(matches!(error, StoreError::TooLarge { limit_bytes: 2, .. }), "{error}");
        store.probe().await.unwrap();
        assert_eq!(sorted_list(&store, "jobs").await, ["jobs/1.json"]);
    }

    #[tokio::test]
    async fn listing_shows_what_is_directly_under_a_folder() {
        let (store, objects) = in_memory("p");
        for k in ["jobs/a.json", "jobs/b.json", "jobs/old/c.json", "results/r.json"] {
            store.put(&key(k), Bytes::from_static(b"x")).await.unwrap();
        }
        // Written by someone else outside the prefix, or under a name no key can have.
        objects.put(&Path::from("other/jobs/z.json"), PutPayload::from_static(b"x")).await.unwrap();
        objects.put(&Path::from("p/jobs/with space.json"), PutPayload::from_static(b"x")).await.unwrap();
        assert_eq!(sorted_list(&store, "jobs").await, ["jobs/a.json", "jobs/b.json", "jobs/old"]);
        assert!(sorted_list(&store, "nothing").await.is_empty());
    }

    #[tokio::test]
    async fn two_stores_on_one_bucket_share_values_only_within_a_prefix() {
        let objects = Arc::new(InMemory::new());
        let replica_a = S3Store::with_objects(objects.clone(), "prod".into(), "s3://b/prod");
        let replica_b = S3Store::with_objects(objects.clone(), "prod".into(), "s3://b/prod");
        let staging = S3Store::with_objects(objects, "staging".into(), "s3://b/staging");
        replica_a.put(&key("jobs/j.json"), Bytes::from_static(b"done")).await.unwrap();
        assert_eq!(replica_b.get(&key("jobs/j.json")).await.unwrap().unwrap(), "done");
        assert_eq!(staging.get(&key("jobs/j.json")).await.unwrap(), None);
    }

    #[tokio::test]
    async fn an_unreachable_endpoint_fails_at_open_not_later() {
        // A loopback port that was just free: the connection is refused at once.
        let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
        let builder = AmazonS3Builder::new()
            .with_endpoint(format!("http://127.0.0.1:{port}"))
            .with_allow_http(true)
            .with_access_key_id("test")
            .with_secret_access_key("test")
            .with_region("us-east-1");
        let error = S3Store::open_with(builder, "s3://results/x").await.unwrap_err();
        assert!(error.to_string().contains("not usable"), "{error}");
    }

    /// Against a real S3-protocol server: `scripts/ci/70-s3.sh` starts one and runs this with
    /// `DUODANCE_TEST_S3_URL` and the AWS variables set.
    #[tokio::test]
    #[ignore = "needs an S3 server: run by scripts/ci/70-s3.sh"]
    async fn a_real_s3_server_round_trips_values() {
        let url = std::env::var("DUODANCE_TEST_S3_URL").expect("DUODANCE_TEST_S3_URL");
        let store = S3Store::open(&url).await.unwrap();
        let id = uuid::Uuid::new_v4().simple().to_string();
        let record = key(&format!("test-{id}/jobs/a.json"));
        assert_eq!(store.get(&record).await.unwrap(), None);
        store.put(&record, Bytes::from_static(b"{\"state\":\"queued\"}")).await.unwrap();
        store.put(&record, Bytes::from_static(b"{\"state\":\"succeeded\"}")).await.unwrap();
        assert_eq!(store.get(&record).await.unwrap().unwrap(), "{\"state\":\"succeeded\"}");
        let listed: Vec<String> =
            store.list(&key(&format!("test-{id}/jobs"))).await.unwrap().iter().map(|k| k.to_string()).collect();
        assert_eq!(listed, [record.to_string()]);
    }
}
