//! `/v1/jobs…`: submit (with `Idempotency-Key`), poll, stream progress (SSE), cancel, fetch.
//!
//! Every route sees only the caller's jobs (`AppState::tenant`, one tenant per API key), and an
//! `Idempotency-Key` is the caller's own: the same text from two keys names two requests.

use std::convert::Infallible;
use std::sync::Arc;

use axum::extract::State;
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::sse::{Event, KeepAlive, KeepAliveStream, Sse};
use axum::response::{IntoResponse, Response};
use axum::Json;
use bytes::Bytes;
use futures_util::stream::{self, BoxStream, StreamExt};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::{Job, JobError, JobMeta, JobRecord, JobRegistry, JobState, MAX_RECORD_BYTES};
use crate::http::extract::{ApiPath, ApiQuery, GenerationQuery, ResultQuery, Upload};
use crate::http::generation::{self, Prepared};
use crate::http::output::OutputSpec;
use crate::http::problem::ApiError;
use crate::http::results::{self, StoredResult};
use crate::http::state::AppState;
use crate::store::{StoreError, StoreKey};
use duodance_engine::{CancellationToken, GivenMotion};
use duodance_error_code::ErrorCode;

/// Links of a job, relative to the service root.
#[derive(Debug, Serialize)]
struct JobLinks {
    #[serde(rename = "self")]
    this: String,
    events: String,
    result: String,
}

/// The body of every job answer: the record, the live queue position and links.
#[derive(Debug, Serialize)]
pub struct JobView {
    #[serde(flatten)]
    record: JobRecord,
    /// Jobs ahead of this one on this replica; `null` unless queued here.
    queue_position: Option<usize>,
    links: JobLinks,
}

fn view(jobs: &JobRegistry, record: JobRecord) -> JobView {
    let this = format!("/v1/jobs/{}", record.id);
    JobView {
        queue_position: jobs.queue_position(&record.id),
        links: JobLinks { events: format!("{this}/events"), result: format!("{this}/result"), this },
        record,
    }
}

fn job_response(status: StatusCode, view: JobView) -> Response {
    let location = HeaderValue::from_str(&view.links.this).expect("ids are hex");
    (status, [(header::LOCATION, location)], Json(view)).into_response()
}

/// What an `Idempotency-Key` was first used for.
#[derive(Debug, Serialize, Deserialize)]
struct IdempotencyRecord {
    job_id: String,
    result_key: results::ResultKey,
}

/// The store key of the header's value for `tenant`, checked: 1–255 visible ASCII characters.
fn idempotency_key(headers: &HeaderMap, tenant: Option<&str>) -> Result<Option<StoreKey>, ApiError> {
    let Some(value) = headers.get("idempotency-key") else { return Ok(None) };
    let text = value.to_str().unwrap_or("");
    if text.is_empty() || text.len() > 255 || !text.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(ApiError::invalid("Idempotency-Key", "must be 1–255 visible ASCII characters"));
    }
    // Hashed: the client's text never becomes a path. Without authentication the text alone,
    // as before tenants existed; with it, the tenant too (a newline cannot be in either).
    let hashed = match tenant {
        None => Sha256::digest(text.as_bytes()),
        Some(tenant) => Sha256::digest(format!("{tenant}\n{text}").as_bytes()),
    };
    Ok(Some(StoreKey::new(format!("idempotency/{}.json", hex::encode(hashed)))?))
}

/// The job an earlier request with this `Idempotency-Key` created, when it still answers for
/// the key: not when it is gone, its record is damaged, or it failed retryably (then the
/// resubmission is a new attempt, as the IETF Idempotency-Key draft has it).
async fn earlier_job(
    state: &AppState,
    key: &StoreKey,
    prepared: &Prepared,
    tenant: Option<&str>,
) -> Result<Option<JobRecord>, ApiError> {
    let bytes = match state.store.get_capped(key, MAX_RECORD_BYTES).await {
        Ok(Some(bytes)) => bytes,
        Ok(None) => return Ok(None),
        Err(StoreError::TooLarge { .. }) => {
            tracing::warn!(%key, "an idempotency record is over the size limit; the key starts a new job");
            return Ok(None);
        }
        Err(e) => return Err(e.into()),
    };
    let earlier: IdempotencyRecord = match serde_json::from_slice(&bytes) {
        Ok(earlier) => earlier,
        Err(e) => {
            tracing::warn!(%key, error = %e, "an idempotency record is damaged; the key starts a new job");
            return Ok(None);
        }
    };
    if earlier.result_key != prepared.key {
        return Err(ApiError::IdempotencyConflict);
    }
    match state.jobs.get(&earlier.job_id, tenant).await {
        Ok(Some(job)) => {
            let retryable =
                job.record.state == JobState::Failed && job.record.error.as_ref().is_some_and(|e| e.retryable);
            Ok((!retryable).then_some(job.record))
        }
        Ok(None) | Err(ApiError::JobRecordDamaged(_)) => Ok(None),
        Err(e) => Err(e),
    }
}

/// `POST /v1/jobs`.
pub async fn create_job(
    State(state): State<AppState>,
    query: GenerationQuery,
    headers: HeaderMap,
    mut upload: Upload,
) -> Result<Response, ApiError> {
    // Checked now so a job never ends with a result nobody can fetch in its default format.
    let GenerationQuery { output, options } = query;
    OutputSpec::choose(&output, &headers, "json")?;
    if upload.characters.iter().any(Option::is_some) {
        return Err(ApiError::invalid("lead_character", "characters are danced on by POST /v1/dances only"));
    }
    let format = super::ResultFormat::of(output);
    let motion = generation::read_motion(&state, upload.lead.take(), upload.prefix.take()).await?;
    // The given dances are hashed into the key like the audio, so an `Idempotency-Key` reused
    // with another lead or prefix is a conflict.
    let prepared = generation::prepare(&state, &upload.audio, options, &motion)?;
    let tenant = state.tenant(&headers)?;
    let idempotency = idempotency_key(&headers, tenant.as_deref())?;
    let _serialised = match &idempotency {
        Some(_) => Some(state.jobs.idempotency_lock.lock().await),
        None => None,
    };
    if let Some(key) = &idempotency {
        if let Some(record) = earlier_job(&state, key, &prepared, tenant.as_deref()).await? {
            return Ok(job_response(StatusCode::OK, view(&state.jobs, record)));
        }
    }
    let record = JobRegistry::new_record(
        prepared.key.clone(),
        format,
        prepared.request.model().name.clone(),
        prepared.request.model().version.clone(),
        prepared.request.options().clone(),
    );
    // The key's record is written before its job starts, so a job never runs unanswerable by its
    // key (a failed write refuses the request, and no work starts). A job that then fails to
    // start leaves a record naming no job: the key's next request starts a new one.
    if let Some(key) = &idempotency {
        let earlier = IdempotencyRecord { job_id: record.id.clone(), result_key: prepared.key.clone() };
        let bytes = serde_json::to_vec(&earlier).expect("plain data always serialises");
        state.store.put(key, Bytes::from(bytes)).await?;
    }
    let audio = Vec::from(std::mem::take(&mut upload.audio));
    let record = start_job(&state, record, audio, motion, &prepared, tenant).await?;
    drop(upload);
    Ok(job_response(StatusCode::ACCEPTED, view(&state.jobs, record)))
}

/// Starts `record`, the new job of `tenant`: done at once when the result is stored intact, else
/// queued on the engine (refused with `overloaded` when the queue is full, and then no job exists).
async fn start_job(
    state: &AppState,
    mut record: JobRecord,
    audio: Vec<u8>,
    motion: GivenMotion,
    prepared: &Prepared,
    tenant: Option<String>,
) -> Result<JobRecord, ApiError> {
    // A damaged result is generated again, like a missing one; the new one replaces it.
    if let StoredResult::Found { sum, .. } = results::load_checked(state, &prepared.key, None).await? {
        state.metrics.count_cache_hit();
        record.end(JobState::Succeeded, None);
        state.jobs.persist(&record, &JobMeta { tenant, result: Some(sum) }).await?;
        return Ok(record);
    }
    let cancel = CancellationToken::new();
    state.jobs.track(record.clone(), tenant, cancel.clone());
    let jobs = state.jobs.clone();
    let id = record.id.clone();
    let progress = Arc::new(move |event| jobs.advance(&id, event));
    let submitted = match generation::submit(state, audio, motion, prepared, progress, cancel.clone()) {
        Ok(submitted) => submitted,
        Err(e) => {
            state.jobs.forget(&record.id);
            return Err(e);
        }
    };
    // Written before the waiting task starts; the registry orders every later write after it.
    if let Err(e) = state.jobs.write_created(&record.id).await {
        cancel.cancel();
        state.jobs.forget(&record.id);
        return Err(e.into());
    }
    let (task_state, prepared, id) = (state.clone(), prepared.clone(), record.id.clone());
    tokio::spawn(async move {
        let (end_state, error, result) = match generation::finish(&task_state, &prepared, submitted).await {
            // Without a sum the result is still checked against its own header when read.
            Ok(dance) => (JobState::Succeeded, None, results::sum_of(&dance).ok()),
            Err(e) if e.code() == ErrorCode::Canceled => {
                (JobState::Canceled, Some(JobError::new(ErrorCode::Canceled, e.to_string())), None)
            }
            Err(e) => (JobState::Failed, Some(JobError::new(e.code(), public_detail(&e))), None),
        };
        if let Err(e) = task_state.jobs.end(&id, end_state, error, result).await {
            tracing::error!(job = %id, error = %e, "could not record the end of a job");
        }
    });
    Ok(record)
}

/// What a job's `error.detail` may say: internal causes stay in the log.
fn public_detail(error: &ApiError) -> String {
    if error.code() == ErrorCode::Internal {
        tracing::error!(%error, "job failed");
        "internal error; the server log has the details".into()
    } else {
        error.to_string()
    }
}

/// The job `id` of `tenant` (404 for another tenant's, as for none).
async fn find(state: &AppState, id: &str, tenant: Option<&str>) -> Result<Job, ApiError> {
    state.jobs.get(id, tenant).await?.ok_or_else(|| ApiError::NotFound(format!("job `{id}`")))
}

/// `GET /v1/jobs/{id}`.
pub async fn get_job(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<Json<JobView>, ApiError> {
    let job = find(&state, &id, state.tenant(&headers)?.as_deref()).await?;
    Ok(Json(view(&state.jobs, job.record)))
}

/// `DELETE /v1/jobs/{id}`: cancels a queued or running job; a finished job is left as it is.
pub async fn cancel_job(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<Json<JobView>, ApiError> {
    let tenant = state.tenant(&headers)?;
    let record =
        state.jobs.cancel(&id, tenant.as_deref()).await?.ok_or_else(|| ApiError::NotFound(format!("job `{id}`")))?;
    Ok(Json(view(&state.jobs, record)))
}

/// `GET /v1/jobs/{id}/events`: one `status` event per change (progress coalesced to what a
/// reader keeps up with), ending after the terminal state or at server shutdown. A job live on
/// another replica is followed by polling its stored record once per `SYNC_INTERVAL`.
pub async fn job_events(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    headers: HeaderMap,
) -> Result<Sse<KeepAliveStream<BoxStream<'static, Result<Event, Infallible>>>>, ApiError> {
    let tenant = state.tenant(&headers)?;
    let jobs = state.jobs.clone();
    let event = {
        let jobs = jobs.clone();
        move |record: JobRecord| {
            let data = serde_json::to_string(&view(&jobs, record)).expect("a job view always serialises");
            Ok(Event::default().event("status").data(data))
        }
    };
    let events: BoxStream<'static, Result<Event, Infallible>> = match jobs.subscribe(&id, tenant.as_deref()) {
        Some(receiver) => stream::unfold(Some((receiver, true)), move |next| {
            let event = event.clone();
            async move {
                let (mut receiver, first) = next?;
                if !first && receiver.changed().await.is_err() {
                    return None;
                }
                let record = receiver.borrow_and_update().clone();
                let more = (!record.state.is_terminal()).then_some((receiver, false));
                Some((event(record), more))
            }
        })
        .boxed(),
        // Running on another replica (or finished): follow its record in the store, which the
        // owner updates at most once per `SYNC_INTERVAL`.
        None => {
            let first = find(&state, &id, tenant.as_deref()).await?.record;
            stream::unfold(Some((first, true)), move |next| {
                let (event, jobs, id, tenant) = (event.clone(), jobs.clone(), id.clone(), tenant.clone());
                async move {
                    let (mut record, first) = next?;
                    if !first {
                        loop {
                            tokio::time::sleep(super::SYNC_INTERVAL).await;
                            match jobs.get(&id, tenant.as_deref()).await {
                                Ok(Some(latest)) if latest.record != record => {
                                    record = latest.record;
                                    break;
                                }
                                Ok(Some(_)) => {}
                                // Gone or unreadable: end the stream; the client polls the job.
                                Ok(None) | Err(_) => return None,
                            }
                        }
                    }
                    let more = (!record.state.is_terminal()).then(|| (record.clone(), false));
                    Some((event(record), more))
                }
            })
            .boxed()
        }
    };
    let until_shutdown = events.take_until(state.shutdown.clone().cancelled_owned()).boxed();
    Ok(Sse::new(until_shutdown).keep_alive(KeepAlive::default()))
}

/// `GET /v1/jobs/{id}/result`: the dance of a succeeded job, in the requested encoding. A
/// result that is missing or damaged is never served: the job is recorded failed
/// (`result_damaged`, retryable) and answered as such.
pub async fn job_result(
    State(state): State<AppState>,
    ApiPath(id): ApiPath<String>,
    ApiQuery(query): ApiQuery<ResultQuery>,
    headers: HeaderMap,
) -> Result<Response, ApiError> {
    let job = find(&state, &id, state.tenant(&headers)?.as_deref()).await?;
    let record = &job.record;
    match record.state {
        JobState::Queued | JobState::Running => return Err(ApiError::JobNotReady { state: record.state.name() }),
        JobState::Failed | JobState::Canceled => return Err(ApiError::JobFailed { state: record.state.name() }),
        JobState::Succeeded => {}
    }
    let spec = OutputSpec::choose(&record.format.fetched_with(query), &headers, "json")?;
    if results::client_has(&headers, &record.result_key, &spec) {
        return Ok(results::not_modified(&record.result_key, &spec));
    }
    let damage = match results::load_checked(&state, &record.result_key, job.meta.result.as_ref()).await? {
        StoredResult::Found { dance, .. } => {
            return results::dance_response(&state, &dance, &record.result_key, &spec, true)
        }
        StoredResult::Missing => "missing".to_owned(),
        StoredResult::Damaged(why) => format!("damaged ({why})"),
    };
    if let Err(e) = state.jobs.fail_lost_result(&job, &damage).await {
        tracing::error!(job = %id, error = %e, "could not record a job whose result is lost");
    }
    Err(ApiError::JobFailed { state: JobState::Failed.name() })
}
