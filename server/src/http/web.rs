//! The web page at `/` (sources in `server/web/`): one HTML file, one JavaScript module and the
//! vendored three.js, embedded in the binary at compile time so the service needs no files beside
//! it and the page works without internet access.
//!
//! URLs: `/` is the page; `/web/<path>` serves `server/web/<path>` for the embedded files only.
//! Vendored files carry their version in the path, so they are cached as immutable; the page and
//! its module are small and revalidated on every load, so a new server version shows at once.

use axum::extract::Path;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use tower_http::compression::CompressionLayer;

use super::problem::ApiError;

/// One embedded file of the page, addressed as `/web/{path}`.
struct Asset {
    /// Path relative to `server/web/`.
    path: &'static str,
    content_type: &'static str,
    body: &'static [u8],
}

const JAVASCRIPT: &str = "text/javascript; charset=utf-8";
const HTML: &str = "text/html; charset=utf-8";
const TEXT: &str = "text/plain; charset=utf-8";

/// Files under this folder have a version in their path and never change at a URL.
const VENDOR_PREFIX: &str = "vendor/";

macro_rules! asset {
    ($path:literal, $content_type:expr) => {
        Asset {
            path: $path,
            content_type: $content_type,
            body: include_bytes!(concat!(env!("CARGO_MANIFEST_DIR"), "/web/", $path)),
        }
    };
}

const INDEX: Asset = asset!("index.html", HTML);

/// Everything `index.html` loads, directly or through module imports; the tests below check that
/// every import resolves to an entry of this list.
const ASSETS: &[Asset] = &[
    asset!("app.js", JAVASCRIPT),
    asset!("vendor/three-0.187.0/LICENSE", TEXT),
    asset!("vendor/three-0.187.0/build/three.module.js", JAVASCRIPT),
    asset!("vendor/three-0.187.0/build/three.core.js", JAVASCRIPT),
    asset!("vendor/three-0.187.0/examples/jsm/loaders/GLTFLoader.js", JAVASCRIPT),
    asset!("vendor/three-0.187.0/examples/jsm/utils/BufferGeometryUtils.js", JAVASCRIPT),
    asset!("vendor/three-0.187.0/examples/jsm/utils/SkeletonUtils.js", JAVASCRIPT),
    asset!("vendor/three-0.187.0/examples/jsm/controls/OrbitControls.js", JAVASCRIPT),
];

/// Routes of the page: `GET /` and `GET /web/{*path}` (HEAD too). Stateless, so it merges into a
/// router of any state: `app.merge(web::router())`. Gzip when the browser accepts it: the page
/// loads 2.3 MB of JavaScript, 0.48 MB gzipped (benchmarks/shipping.md).
pub fn router<S: Clone + Send + Sync + 'static>() -> Router<S> {
    Router::new()
        .route("/", get(|| async { serve(&INDEX) }))
        .route("/web/{*path}", get(web_file))
        .layer(CompressionLayer::new())
}

async fn web_file(Path(path): Path<String>) -> Result<Response, ApiError> {
    let asset = ASSETS.iter().find(|asset| asset.path == path);
    asset.map(serve).ok_or_else(|| ApiError::NotFound(format!("web page file `{path}`")))
}

fn serve(asset: &Asset) -> Response {
    let cache_control =
        if asset.path.starts_with(VENDOR_PREFIX) { "public, max-age=31536000, immutable" } else { "no-cache" };
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(asset.content_type)),
            (header::CACHE_CONTROL, HeaderValue::from_static(cache_control)),
            (header::X_CONTENT_TYPE_OPTIONS, HeaderValue::from_static("nosniff")),
        ],
        asset.body,
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use axum::http::{Request, StatusCode};
    use tower::ServiceExt;

    async fn get(uri: &str) -> Response {
        let app: Router = router();
        app.oneshot(Request::get(uri).body(Body::empty()).unwrap()).await.unwrap()
    }

    async fn body_text(response: Response) -> String {
        let bytes = axum::body::to_bytes(response.into_body(), usize::MAX).await.unwrap();
        String::from_utf8(bytes.to_vec()).unwrap()
    }

    fn header_of(response: &Response, name: header::HeaderName) -> &str {
        response.headers().get(name).unwrap().to_str().unwrap()
    }

    #[tokio::test]
    async fn the_page_is_served_at_the_root_and_loads_its_module() {
        let response = get("/").await;
        assert_eq!(response.status(), StatusCode::OK);
        assert_eq!(header_of(&response, header::CONTENT_TYPE), HTML);
        assert_eq!(header_of(&response, header::CACHE_CONTROL), "no-cache");
        let html = body_text(response).await;
        assert!(html.contains(r#"<script type="module" src="./web/app.js">"#));
    }

    #[tokio::test]
    async fn vendored_files_are_immutable_and_the_module_is_revalidated() {
        let vendored = get("/web/vendor/three-0.187.0/build/three.module.js").await;
        assert_eq!(vendored.status(), StatusCode::OK);
        assert_eq!(header_of(&vendored, header::CONTENT_TYPE), JAVASCRIPT);
        assert!(header_of(&vendored, header::CACHE_CONTROL).contains("immutable"));
        let module = get("/web/app.js").await;
        assert_eq!(header_of(&module, header::CACHE_CONTROL), "no-cache");
    }

    #[tokio::test]
    async fn files_are_gzipped_only_for_browsers_that_accept_it() {
        let uri = "/web/vendor/three-0.187.0/build/three.core.js";
        let asset = ASSETS.iter().find(|a| uri.ends_with(a.path)).unwrap();
        let app: Router = router();
        let request = Request::get(uri).header(header::ACCEPT_ENCODING, "gzip").body(Body::empty()).unwrap();
        let gzipped = app.oneshot(request).await.unwrap();
        assert_eq!(header_of(&gzipped, header::CONTENT_ENCODING), "gzip");
        let compressed = axum::body::to_bytes(gzipped.into_body(), usize::MAX).await.unwrap();
        assert_eq!(&compressed[..2], [0x1f, 0x8b], "gzip magic");
        assert!(compressed.len() < asset.body.len() / 3, "{} of {} bytes", compressed.len(), asset.body.len());

        let plain = get(uri).await;
        assert!(plain.headers().get(header::CONTENT_ENCODING).is_none());
        assert_eq!(axum::body::to_bytes(plain.into_body(), usize::MAX).await.unwrap(), asset.body);
    }

    #[tokio::test]
    async fn unknown_files_and_escapes_are_not_found_problems() {
        for uri in ["/web/nope.js", "/web/../Cargo.toml", "/web/vendor/", "/web/index.html/x"] {
            let response = get(uri).await;
            assert_eq!(response.status(), StatusCode::NOT_FOUND, "{uri}");
            assert_eq!(header_of(&response, header::CONTENT_TYPE), "application/problem+json");
            let problem: serde_json::Value = serde_json::from_str(&body_text(response).await).unwrap();
            assert_eq!(problem["code"], "not_found", "{uri}");
        }
    }

    /// The import map of index.html: (specifier or prefix, URL relative to the page).
    fn import_map(html: &str) -> Vec<(String, String)> {
        let start = html.find(r#"<script type="importmap">"#).expect("index.html has an import map");
        let json_start = start + html[start..].find('{').unwrap();
        let json_end = json_start + html[json_start..].find("</script>").unwrap();
        let map: serde_json::Value = serde_json::from_str(&html[json_start..json_end]).unwrap();
        let imports = map["imports"].as_object().unwrap();
        imports.iter().map(|(k, v)| (k.clone(), v.as_str().unwrap().to_owned())).collect()
    }

    /// Module specifiers of the top-level `import … from '…'` / `export … from '…'` statements.
    fn static_imports(source: &str) -> Vec<String> {
        source
            .lines()
            .filter(|line| ["import ", "export ", "} "].iter().any(|start| line.starts_with(start)))
            .filter_map(|line| {
                let rest = line.trim_end().strip_suffix(';').unwrap_or(line).split(" from ").nth(1)?;
                Some(rest.trim_matches(|c| c == '\'' || c == '"').to_owned())
            })
            .collect()
    }

    /// Resolves `specifier` imported by `importer` (both paths relative to `server/web/`) as a
    /// browser would with the page's import map, whose URLs `./web/x` are embedded paths `x`.
    fn resolve(specifier: &str, importer: &str, map: &[(String, String)]) -> String {
        if specifier.starts_with("./") || specifier.starts_with("../") {
            let mut segments: Vec<&str> = importer.split('/').collect();
            segments.pop();
            for part in specifier.split('/') {
                match part {
                    "." => {}
                    ".." => {
                        segments.pop();
                    }
                    _ => segments.push(part),
                }
            }
            return segments.join("/");
        }
        let exact = map.iter().find(|(key, _)| key == specifier).map(|(_, target)| target.clone());
        let by_prefix = || {
            map.iter()
                .find(|(key, _)| key.ends_with('/') && specifier.starts_with(key.as_str()))
                .map(|(key, target)| format!("{target}{}", &specifier[key.len()..]))
        };
        let url = exact
            .or_else(by_prefix)
            .unwrap_or_else(|| panic!("`{importer}` imports `{specifier}`, which the import map does not map"));
        url.strip_prefix("./web/").unwrap_or_else(|| panic!("{url} is not under ./web/")).to_owned()
    }

    #[test]
    fn every_module_the_page_loads_is_embedded() {
        let html = std::str::from_utf8(INDEX.body).unwrap();
        let map = import_map(html);
        let mut pending = vec!["app.js".to_owned()];
        let mut seen = Vec::new();
        while let Some(path) = pending.pop() {
            if seen.contains(&path) {
                continue;
            }
            let asset = ASSETS.iter().find(|a| a.path == path).unwrap_or_else(|| panic!("{path} not embedded"));
            for specifier in static_imports(std::str::from_utf8(asset.body).unwrap()) {
                pending.push(resolve(&specifier, &path, &map));
            }
            seen.push(path);
        }
        // app.js, three (module + core), GLTFLoader and its two utils, OrbitControls.
        assert_eq!(seen.len(), 7, "modules reached: {seen:?}");
        let unreached: Vec<_> =
            ASSETS.iter().filter(|a| a.content_type == JAVASCRIPT && !seen.contains(&a.path.to_owned())).collect();
        assert!(
            unreached.is_empty(),
            "embedded but never loaded: {:?}",
            unreached.iter().map(|a| a.path).collect::<Vec<_>>()
        );
    }
}
