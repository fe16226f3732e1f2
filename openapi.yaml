openapi: 3.1.0
info:
  title: DuoDance
  version: 0.1.0
  summary: Music in, a two-person partner dance out.
  description: |
    Upload a song; get a dance for a lead and a follow as JSON, glTF/GLB or BVH.

    - `POST /v1/dances` generates while the client waits (clips up to the server's
      `--max-sync-audio-s`; longer songs are cut to it). Closing the connection cancels the work.
    - `POST /v1/jobs` queues a generation of the whole song; poll `GET /v1/jobs/{id}` or stream
      `GET /v1/jobs/{id}/events`, then fetch `GET /v1/jobs/{id}/result` in any format.

    Results are content-addressed (audio bytes, given dance documents, model version, options,
    seed): the same request returns the same bytes, from the store when it was made before.

    A multipart upload may also give motion to keep (inpainting, with the same model): the part
    `lead` (reactive mode: the given lead is danced from the first frame on and only a follow is
    generated for it) or the part `prefix` (continue a dance: its last `prefix_s` seconds become
    the new dance's first frames). Both are `Dance` documents as this API returns them, with root
    motion kept; a document that cannot be used is a 422 `invalid_motion` naming what is wrong. Every error is
    `application/problem+json` with a stable `code` (docs/contracts.md §6). When all workers and
    the queue are busy the answer is an immediate 503 with `Retry-After`.

    With `--api-keys` set, `/v1/*` needs `Authorization: Bearer <key>`; health and metrics do not.
  license:
    name: MIT OR Apache-2.0
    identifier: MIT
servers:
  - url: http://127.0.0.1:8080
security:
  - {}
  - bearer: []

paths:
  /v1/dances:
    post:
      operationId: createDance
      summary: Generate a dance synchronously
      parameters:
        - $ref: "#/components/parameters/format"
        - $ref: "#/components/parameters/dancer"
        - $ref: "#/components/parameters/in_place"
        - $ref: "#/components/parameters/rig"
        - $ref: "#/components/parameters/root_bone"
        - $ref: "#/components/parameters/skeleton_only"
        - $ref: "#/components/parameters/model"
        - $ref: "#/components/parameters/seed"
        - $ref: "#/components/parameters/steps"
        - $ref: "#/components/parameters/guidance"
        - $ref: "#/components/parameters/eta"
        - $ref: "#/components/parameters/start_s"
        - $ref: "#/components/parameters/duration_s"
        - $ref: "#/components/parameters/prefix_s"
        - $ref: "#/components/parameters/beat_sync"
        - $ref: "#/components/parameters/cleanup"
        - $ref: "#/components/parameters/loop"
        - name: If-None-Match
          in: header
          description: An `ETag` of an earlier answer; 304 when this request would give it again.
          schema: { type: string }
      requestBody:
        $ref: "#/components/requestBodies/Audio"
      responses:
        "200":
          $ref: "#/components/responses/Dance"
        "304":
          $ref: "#/components/responses/NotModified"
        "400": { $ref: "#/components/responses/Problem" }
        "401": { $ref: "#/components/responses/Problem" }
        "404": { $ref: "#/components/responses/Problem" }
        "408": { $ref: "#/components/responses/Problem" }
        "413": { $ref: "#/components/responses/Problem" }
        "414": { $ref: "#/components/responses/Problem" }
        "415": { $ref: "#/components/responses/Problem" }
        "422": { $ref: "#/components/responses/Problem" }
        "500": { $ref: "#/components/responses/Problem" }
        "503": { $ref: "#/components/responses/Overloaded" }
        "504": { $ref: "#/components/responses/Problem" }

  /v1/jobs:
    post:
      operationId: createJob
      summary: Queue a generation
      description: |
        202 with the new job and its `Location`. An `Idempotency-Key` makes retries safe: the
        same key with the same request (the given dance documents included) returns the first
        job (200), unless that job failed retryably (`error.retryable`: `interrupted`,
        `result_damaged`, …; then the request is a new attempt, 202); with a different request,
        409. The key's record is stored before the job starts: when it cannot be, the request
        fails with the storage's error (`storage_unavailable` for a full or failing disk) and no
        job starts. With `--api-keys`, keys and jobs belong to the API key that made them: the same
        `Idempotency-Key` text from another API key is another request, and every job route
        answers 404 for another key's job. When the result exists already the job is
        created `succeeded`. The audio and any given dance travel with the job in memory and are
        not stored: a job interrupted by a restart must be submitted again. Audio problems end
        the job `failed`; an unusable `lead` or `prefix` is refused at once (422).
      parameters:
        - $ref: "#/components/parameters/format"
        - $ref: "#/components/parameters/dancer"
        - $ref: "#/components/parameters/in_place"
        - $ref: "#/components/parameters/rig"
        - $ref: "#/components/parameters/root_bone"
        - $ref: "#/components/parameters/skeleton_only"
        - $ref: "#/components/parameters/model"
        - $ref: "#/components/parameters/seed"
        - $ref: "#/components/parameters/steps"
        - $ref: "#/components/parameters/guidance"
        - $ref: "#/components/parameters/eta"
        - $ref: "#/components/parameters/start_s"
        - $ref: "#/components/parameters/duration_s"
        - $ref: "#/components/parameters/prefix_s"
        - $ref: "#/components/parameters/beat_sync"
        - $ref: "#/components/parameters/cleanup"
        - $ref: "#/components/parameters/loop"
        - name: Idempotency-Key
          in: header
          schema: { type: string, minLength: 1, maxLength: 255 }
      requestBody:
        $ref: "#/components/requestBodies/Audio"
      responses:
        "200":
          description: The job an earlier request with this `Idempotency-Key` created.
          headers:
            Location: { $ref: "#/components/headers/Location" }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "202":
          description: The job was created.
          headers:
            Location: { $ref: "#/components/headers/Location" }
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/Problem" }
        "401": { $ref: "#/components/responses/Problem" }
        "404": { $ref: "#/components/responses/Problem" }
        "408": { $ref: "#/components/responses/Problem" }
        "409": { $ref: "#/components/responses/Problem" }
        "413": { $ref: "#/components/responses/Problem" }
        "414": { $ref: "#/components/responses/Problem" }
        "415": { $ref: "#/components/responses/Problem" }
        "422": { $ref: "#/components/responses/Problem" }
        "500": { $ref: "#/components/responses/Problem" }
        "503": { $ref: "#/components/responses/Overloaded" }

  /v1/jobs/{id}:
    parameters:
      - $ref: "#/components/parameters/job_id"
    get:
      operationId: getJob
      summary: A job's state and progress
      description: |
        Any replica sharing the store answers. For a job running on another replica, state and
        progress are that replica's last store write (at most about 1 s old).
      responses:
        "200":
          description: The job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/Problem" }
        "401": { $ref: "#/components/responses/Problem" }
        "404": { $ref: "#/components/responses/Problem" }
        "410": { $ref: "#/components/responses/Problem" }
        "500": { $ref: "#/components/responses/Problem" }
        "503": { $ref: "#/components/responses/Overloaded" }
    delete:
      operationId: cancelJob
      summary: Cancel a job
      description: A queued or running job becomes `canceled`; a finished job is returned unchanged.
      responses:
        "200":
          description: The job after the cancellation.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/Problem" }
        "401": { $ref: "#/components/responses/Problem" }
        "404": { $ref: "#/components/responses/Problem" }
        "410": { $ref: "#/components/responses/Problem" }
        "500": { $ref: "#/components/responses/Problem" }
        "503": { $ref: "#/components/responses/Overloaded" }

  /v1/jobs/{id}/events:
    parameters:
      - $ref: "#/components/parameters/job_id"
    get:
      operationId: streamJobEvents
      summary: Server-Sent Events of a job's progress
      description: |
        One `status` event (data: a `Job`) at once and after every change; the stream ends after
        the job's final state. Progress events are coalesced when the reader is slower than the
        denoiser. On a replica other than the one running the job, the stream follows the job's
        stored record, which that replica updates at most once per second.
      responses:
        "200":
          description: "An event stream: each event is `status`, its data a `Job`."
          content:
            text/event-stream:
              schema:
                description: One parsed event (OpenAPI 3.1 has no `itemSchema`; this is per event).
                type: object
                required: [event, data]
                properties:
                  event: { const: status }
                  data:
                    type: string
                    contentMediaType: application/json
                    contentSchema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/Problem" }
        "401": { $ref: "#/components/responses/Problem" }
        "404": { $ref: "#/components/responses/Problem" }
        "410": { $ref: "#/components/responses/Problem" }
        "500": { $ref: "#/components/responses/Problem" }
        "503": { $ref: "#/components/responses/Overloaded" }

  /v1/jobs/{id}/result:
    parameters:
      - $ref: "#/components/parameters/job_id"
    get:
      operationId: getJobResult
      summary: A succeeded job's dance
      description: >-
        In the job's format unless the query names another. A stored result that is missing or
        does not match the length and sha256 its job recorded is never served: the job becomes
        `failed` with the retryable `error.code` `result_damaged`, and this answers 409
        `job_failed`.
      parameters:
        - $ref: "#/components/parameters/format"
        - $ref: "#/components/parameters/dancer"
        - $ref: "#/components/parameters/in_place"
        - $ref: "#/components/parameters/rig"
        - $ref: "#/components/parameters/root_bone"
        - $ref: "#/components/parameters/skeleton_only"
        - name: If-None-Match
          in: header
          schema: { type: string }
      responses:
        "200":
          $ref: "#/components/responses/Dance"
        "304":
          $ref: "#/components/responses/NotModified"
        "400": { $ref: "#/components/responses/Problem" }
        "401": { $ref: "#/components/responses/Problem" }
        "404": { $ref: "#/components/responses/Problem" }
        "409": { $ref: "#/components/responses/Problem" }
        "410": { $ref: "#/components/responses/Problem" }
        "500": { $ref: "#/components/responses/Problem" }
        "503": { $ref: "#/components/responses/Overloaded" }

  /v1/models:
    get:
      operationId: listModels
      summary: The models this server runs
      responses:
        "200":
          description: The models.
          content:
            application/json:
              schema:
                type: object
                required: [models]
                properties:
                  models:
                    type: array
                    items: { $ref: "#/components/schemas/Model" }
        "401": { $ref: "#/components/responses/Problem" }

  /healthz:
    get:
      operationId: healthz
      summary: Liveness
      security: [{}]
      responses:
        "200":
          description: The process answers.
          content:
            application/json:
              schema:
                type: object
                required: [status]
                properties:
                  status: { const: ok }

  /readyz:
    get:
      operationId: readyz
      summary: Readiness
      description: 200 while a model is loaded and the server is not shutting down.
      security: [{}]
      responses:
        "200":
          description: Ready for traffic.
          content:
            application/json:
              schema:
                type: object
                required: [status, models, queue_depth]
                properties:
                  status: { const: ready }
                  models: { type: integer, minimum: 1 }
                  queue_depth: { type: integer, minimum: 0 }
        "503": { $ref: "#/components/responses/Overloaded" }

  /metrics:
    get:
      operationId: metrics
      summary: Prometheus metrics (text exposition format)
      security: [{}]
      responses:
        "200":
          description: Metrics.
          content:
            text/plain:
              schema: { type: string }

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer

  parameters:
    job_id:
      name: id
      in: path
      required: true
      schema: { type: string }
    format:
      name: format
      in: query
      description: >-
        Output format (default json, or the format `Accept` names). `vrma` is one dancer's VRM
        animation (binary glTF with `VRMC_vrm_animation` 1.0, served as `model/gltf-binary`) on the
        VRM rig's T-pose: it needs `dancer`, takes `rig` `vrm` (or the default) and refuses
        `mixamo` and `root_bone` (400 `invalid_parameter`); docs/rigs.md.
      schema: { type: string, enum: [json, gltf, glb, bvh, vrma] }
    dancer:
      name: dancer
      in: query
      description: >-
        One dancer: `bvh` with it is that dancer's BVH (without it, a zip of both); `gltf`/`glb`
        with it hold that dancer's character alone, its bones named without the `lead_`/`follow_`
        prefix; `vrma` requires it. `json` always holds both and refuses it (400 `invalid_parameter`).
      schema: { type: string, enum: [lead, follow] }
    in_place:
      name: in_place
      in: query
      description: Remove the couple's travel across the floor.
      schema: { type: boolean }
    rig:
      name: rig
      in: query
      description: >-
        The skeleton `gltf`/`glb`/`bvh` name and pose their bones on (docs/rigs.md has the bone
        maps): `smpl` (default, ours), `vrm` (VRM 1.0 humanoid bone names, T-pose rest) or
        `mixamo` (Mixamo names, which Unity's Humanoid and most retargeters map by themselves;
        T-pose rest). The joints' world positions are the same on every rig. `json` is always
        `smpl` and refuses another (400 `invalid_parameter`).
      schema: { type: string, enum: [smpl, vrm, mixamo] }
    root_bone:
      name: root_bone
      in: query
      description: >-
        `gltf`/`glb` only (400 `invalid_parameter` otherwise): a ground-plane `root` bone above
        each pelvis carries the character's travel and heading (the pelvis' floor projection and
        yaw), for engines that drive characters by root motion.
      schema: { type: boolean }
    skeleton_only:
      name: skeleton_only
      in: query
      description: >-
        `gltf`/`glb`: the skeletons (their skins, so importers build armatures) and animations
        without the body meshes, for engines that bring their own characters. The other formats
        hold no mesh anyway.
      schema: { type: boolean }
    model:
      name: model
      in: query
      description: A model of `GET /v1/models` (default the server's default model).
      schema: { type: string, pattern: "^[A-Za-z0-9_-][A-Za-z0-9._-]{0,63}$" }
    seed:
      name: seed
      in: query
      description: RNG seed (default 0). Same audio, options, seed and model ⇒ same dance.
      schema: { type: integer, minimum: 0, maximum: 18446744073709551615 }
    steps:
      name: steps
      in: query
      description: DDIM steps (default the model's). A generation's cost grows linearly with them.
      schema: { type: integer, minimum: 1, maximum: 200 }
    guidance:
      name: guidance
      in: query
      description: >-
        Classifier-free guidance weight, one weight for every DDIM step. Default: the model's
        schedule, its `guidance` and, where the model has one, its `early_guidance` for the
        first, noisiest steps (`GET /v1/models`).
      schema: { type: number, minimum: 0, maximum: 20 }
    eta:
      name: eta
      in: query
      description: DDIM eta (default the model's, usually 0).
      schema: { type: number, minimum: 0, maximum: 1 }
    start_s:
      name: start_s
      in: query
      description: Use the audio from this second on (default 0).
      schema: { type: number, minimum: 0 }
    duration_s:
      name: duration_s
      in: query
      description: Use at most this many seconds of audio (default to the end, or the sync cap).
      schema: { type: number, minimum: 1 }
    prefix_s:
      name: prefix_s
      in: query
      description: >-
        With the part `prefix` only: seconds at the end of the prefix dance that become the new
        dance's first frames (default 1; the whole prefix dance when it is shorter). 400
        `invalid_parameter` without a `prefix`.
      schema: { type: number, exclusiveMinimum: 0, maximum: 5 }
    beat_sync:
      name: beat_sync
      in: query
      description: >-
        Beat sync of the generated dancers (default true): the couple's steps moved onto the
        music's dance beats (the rule of docs/contracts.md §2b on the beats the server tracks) by
        a smooth time warp that plays the dance at 80–125% of its own speed, both dancers alike.
        `false` keeps the sampler's timing. Not with a given `lead`, which comes back as sent.
        What it did is recorded in the dance's `generation.beat_sync`.
      schema: { type: boolean }
    cleanup:
      name: cleanup
      in: query
      description: >-
        Contact clean-up of the generated dancers (default true): partners whose bodies pass
        through each other moved apart horizontally (hands that hold kept holding), feet raised
        to the floor where they sink and held still while planted, the legs solved by two-bone IK
        so the pelvis and the upper body keep their motion, except that the pelvis comes down (at
        most 8 cm, eased) where a stretched leg could not reach its locked foot (a given `lead` is
        never changed).
        `false` returns the sampler's raw motion. What it changed is recorded in the dance's
        `generation.cleanup`.
      schema: { type: boolean }
    loop:
      name: loop
      in: query
      description: >-
        Close the dance into a loop, for clips a game repeats (default false): the couple's travel
        and turn from the first frame to the last are taken back, spread evenly over the clip,
        and over the last second every joint eases into the first frame's pose; that closing
        frame is dropped, so the dance comes back one frame shorter and the step from its last
        frame to its first is like the steps before it. Done before the clean-up, which then
        cleans the closed motion; what it did differently at the two ends (a foot planted across
        the seam) is eased in again over the last second. The seam is measured and recorded in
        `generation.loop`. 400 `invalid_parameter` with a given `lead` or `prefix` (their frames
        come back as sent).
      schema: { type: boolean }

  requestBodies:
    Audio:
      required: true
      description: |
        The song, any common container (WAV, FLAC, MP3, Ogg Vorbis, AAC/M4A), as the raw body or
        as the field `audio` of a multipart form. At least 1 s; at most the server's limits
        (`--max-body-bytes`, 64 MiB by default: 413 `payload_too_large` beyond).

        A multipart form may add one dance to keep, as the part `lead` or `prefix` (not both:
        400): a `Dance` JSON document with root motion kept (`root_motion` = `world`; an
        `in_place` export is refused), 30 fps, the 22 SMPL joints of the model's skeleton, at
        most as many frames as the longest accepted song (`--max-audio-s`), and at most
        `--max-motion-bytes` (48 MiB by default, 413 beyond). The JSON export takes about 2.3 KB
        per frame, so the default holds a 10-minute dance (18,000 frames, about 42 MB) beside
        the audio. The new dance starts where the song does, in the given motion's own frame
        (its first kept frame where it was, facing where it faced), and a given `lead` comes back
        exactly as it was sent, frame for frame. Any other part is refused (400).
      content:
        audio/*:
          schema: { type: string, format: binary }
        application/octet-stream:
          schema: { type: string, format: binary }
        multipart/form-data:
          schema:
            type: object
            required: [audio]
            additionalProperties: false
            properties:
              audio: { type: string, format: binary }
              lead:
                type: string
                format: binary
                description: >-
                  Reactive mode: a `Dance` document (schema `Dance`) whose lead is kept from the
                  new dance's first frame for as long as it lasts; only the follow is generated.
              prefix:
                type: string
                format: binary
                description: >-
                  Continuation: a `Dance` document (schema `Dance`) whose last `prefix_s`
                  seconds (both dancers) become the new dance's first frames.
              lead_character:
                type: string
                format: binary
                description: >-
                  `POST /v1/dances` only (a job refuses it: 400): a humanoid character (GLB,
                  VRM, or glTF JSON with embedded buffers; at most `--max-motion-bytes`, which
                  the whole body shares) to dance the lead on. With `format=glb` (no `dancer`,
                  `rig`, `in_place`, `root_bone` or `skeleton_only`: 400 otherwise) the answer is
                  one GLB holding both characters (a dancer without one is our mannequin), their
                  meshes, skins and materials kept, with the animations `dance`, `lead` and
                  `follow` (docs/characters.md). A character without usable humanoid bones, or
                  that is not glTF, is a 422 `invalid_character` naming the dancer and what is
                  wrong (the missing bones by name).
              follow_character:
                type: string
                format: binary
                description: As `lead_character`, for the follow.
          encoding:
            lead: { contentType: application/json }
            prefix: { contentType: application/json }
            lead_character: { contentType: "model/gltf-binary, model/gltf+json, application/octet-stream" }
            follow_character: { contentType: "model/gltf-binary, model/gltf+json, application/octet-stream" }

  headers:
    Location:
      description: The job's URL.
      schema: { type: string }
    ETag:
      description: Entity tag of this encoding of this result.
      schema: { type: string }
    RetryAfter:
      description: Seconds to wait before retrying.
      schema: { type: integer, minimum: 1 }

  responses:
    Dance:
      description: The dance, in the requested format. Immutable (`Cache-Control`), with an `ETag`.
      headers:
        ETag: { $ref: "#/components/headers/ETag" }
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Dance" }
        model/gltf+json:
          schema: { type: object }
        model/gltf-binary:
          schema: { type: string, format: binary }
        text/plain:
          schema: { type: string }
        application/zip:
          schema: { type: string, format: binary }
    NotModified:
      description: The client's copy (`If-None-Match`) is this result.
      headers:
        ETag: { $ref: "#/components/headers/ETag" }
    Problem:
      description: An error, with a stable `code`.
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }
    Overloaded:
      description: >-
        Busy (`overloaded`), not ready (`not_ready`) or the result store takes no writes now
        (`storage_unavailable`); retry after `Retry-After` seconds.
      headers:
        Retry-After: { $ref: "#/components/headers/RetryAfter" }
      content:
        application/problem+json:
          schema: { $ref: "#/components/schemas/Problem" }

  schemas:
    Problem:
      type: object
      required: [type, title, status, code, detail]
      properties:
        type: { type: string }
        title: { type: string }
        status: { type: integer, minimum: 400, maximum: 599 }
        code:
          type: string
          enum: [empty_file, not_audio, unsupported_codec, too_short, too_long, silent, corrupt,
                 invalid_parameter, model_not_found, overloaded, canceled, internal,
                 payload_too_large, unsupported_media_type, not_found, unauthorized, timeout,
                 method_not_allowed, job_not_ready, job_failed, idempotency_conflict, not_ready,
                 upload_timeout, invalid_motion, invalid_character, storage_unavailable, job_record_damaged,
                 uri_too_long, headers_too_large]
        detail: { type: string }

    Job:
      type: object
      required: [id, state, progress, created_at_ms, updated_at_ms, result_key, format, model,
                 model_version, options, error, queue_position, links]
      properties:
        id: { type: string, pattern: "^[0-9a-f]{32}$" }
        state: { type: string, enum: [queued, running, succeeded, failed, canceled] }
        progress: { type: number, minimum: 0, maximum: 1 }
        created_at_ms: { type: integer, description: Unix time, milliseconds. }
        updated_at_ms: { type: integer }
        result_key: { type: string, pattern: "^[0-9a-f]{64}$", description: The result's content address. }
        format:
          type: object
          description: >-
            The result encoding the creating request named; `GET …/result` without a `format`
            uses it, with the options the fetch names on top. Options the request left out are
            absent.
          required: [format, dancer]
          properties:
            format: { type: string }
            dancer: { type: [string, "null"] }
            in_place: { type: boolean }
            rig: { type: string, enum: [smpl, vrm, mixamo] }
            root_bone: { type: boolean }
            skeleton_only: { type: boolean }
        model: { type: string }
        model_version: { type: string }
        options: { $ref: "#/components/schemas/GenerateOptions" }
        error:
          oneOf:
            - type: "null"
            - $ref: "#/components/schemas/JobError"
        queue_position:
          type: [integer, "null"]
          minimum: 0
          description: Jobs ahead of this one on the replica that runs it; null unless queued there.
        links:
          type: object
          required: [self, events, result]
          properties:
            self: { type: string }
            events: { type: string }
            result: { type: string }

    JobError:
      type: object
      required: [code, detail, retryable]
      properties:
        code:
          type: string
          description: >-
            A code of `Problem`, or `interrupted` (the server restarted or shut down) or
            `result_damaged` (the stored result is missing or damaged; resubmit to make it again).
          enum: [empty_file, not_audio, unsupported_codec, too_short, too_long, silent, corrupt,
                 invalid_parameter, model_not_found, overloaded, canceled, internal,
                 payload_too_large, unsupported_media_type, not_found, unauthorized, timeout,
                 method_not_allowed, job_not_ready, job_failed, idempotency_conflict, not_ready,
                 upload_timeout, invalid_motion, invalid_character, storage_unavailable, job_record_damaged,
                 uri_too_long, headers_too_large, interrupted, result_damaged]
        detail: { type: string }
        retryable: { type: boolean }

    GenerateOptions:
      type: object
      required: [model, seed, steps, guidance, eta, start_s, duration_s, prefix_s]
      properties:
        model: { type: [string, "null"] }
        seed: { type: integer, minimum: 0 }
        steps: { type: [integer, "null"] }
        guidance: { type: [number, "null"] }
        eta: { type: [number, "null"] }
        start_s: { type: [number, "null"] }
        duration_s: { type: [number, "null"] }
        prefix_s:
          type: [number, "null"]
          description: Seconds of the `prefix` dance kept; null without one.
        beat_sync:
          type: [boolean, "null"]
          description: Beat sync as asked; null = on (the default).
        cleanup:
          type: [boolean, "null"]
          description: The contact clean-up as asked; null = on (the default).
        loop:
          type: boolean
          description: Present (true) only when the dance was asked to loop.

    Model:
      type: object
      required: [name, version, description, feature_set, default, steps, eta, guidance]
      properties:
        name: { type: string }
        version: { type: string }
        description: { type: string }
        feature_set: { type: string }
        default: { type: boolean }
        steps: { type: integer }
        eta: { type: number }
        guidance: { type: number }
        early_guidance:
          description: The default schedule's weight for the steps with t ≥ min_t; null without one.
          oneOf:
            - $ref: "#/components/schemas/EarlyGuidance"
            - type: "null"
        distillation:
          description: >-
            Present on a guidance-distilled model (its `guidance` is 1 and it runs one row per
            window and step): the teacher's schedule its guidance 1 reproduces. Null otherwise.
          oneOf:
            - $ref: "#/components/schemas/Distillation"
            - type: "null"

    Distillation:
      type: object
      description: >-
        The teacher's guidance schedule a guidance-distilled model learned (manifest
        `training.distillation`, docs/contracts.md §4). A guidance weight g on the model acts as g
        times this schedule.
      required: [guidance, early_guidance, steps]
      properties:
        guidance: { type: number }
        early_guidance:
          oneOf:
            - $ref: "#/components/schemas/EarlyGuidance"
            - type: "null"
        steps: { type: integer, minimum: 1, description: The DDIM steps the student was trained on. }

    EarlyGuidance:
      type: object
      description: >-
        A stronger classifier-free guidance weight for the DDIM steps whose diffusion time is
        t ≥ min_t (docs/contracts.md §5).
      required: [min_t, weight]
      properties:
        min_t: { type: integer, minimum: 0 }
        weight: { type: number }

    # Dance… schemas: owned by the export work (server/crates/export), edited there.
    Dance:
      type: object
      description: >-
        A generated (or ground-truth) duet: the JSON export of `duodance_motion::Dance`. Small
        metadata first, then per-frame arrays with one flat row of numbers per frame (compact,
        and readable row by row by streaming parsers). Metres, Y-up, 30 fps; a dancer at rest
        faces +Z with the left side at +X. Positions are rounded to 1e-5 m, quaternion
        components to 1e-6.
      required: [format, format_version, fps, frame_count, duration_s, root_motion, contact_joints,
                 music, generation, warnings, dancers]
      properties:
        format: { const: duodance-dance }
        format_version: { const: 1, description: Bumped on any incompatible change. }
        fps: { type: number, exclusiveMinimum: 0, description: Frames per second of every per-frame array (30). }
        frame_count: { type: integer, minimum: 1 }
        duration_s:
          type: number
          description: "`(frame_count − 1) / fps`: seconds from the first frame to the last (the glTF animation's length; for a whole song, its duration). For a looped dance (`generation.loop`) `frame_count / fps`, the loop's period: its glTF animations end with a closing key, the first frame again."
        root_motion:
          type: string
          enum: [world, in_place]
          description: >-
            `in_place`: the couple's horizontal travel removed (the midpoint of the two pelvises
            stays at x = z = 0 on every frame); heights, spacing and turns kept.
        contact_joints:
          description: The joints of the `foot_contacts` columns, in order.
          type: array
          items: { type: string }
          minItems: 4
          maxItems: 4
        music: { $ref: "#/components/schemas/DanceMusic" }
        generation: { $ref: "#/components/schemas/DanceGeneration" }
        warnings:
          type: array
          items: { type: string }
          description: Things the user should know, e.g. that the audio was truncated.
        dancers:
          type: object
          required: [lead, follow]
          properties:
            lead: { $ref: "#/components/schemas/DanceDancer" }
            follow: { $ref: "#/components/schemas/DanceDancer" }

    DanceMusic:
      type: object
      description: The music as the beat tracker heard it.
      required: [tempo_bpm, beats_s, duration_s]
      properties:
        tempo_bpm: { type: number }
        beats_s: { type: array, items: { type: number }, description: Beat times, seconds from the start of the used audio. }
        duration_s: { type: number }

    DanceGeneration:
      type: object
      description: How the dance was made, enough to reproduce it with the same model version.
      required: [model, model_version, seed, sampler]
      properties:
        model: { type: string }
        model_version: { type: string }
        seed: { type: integer, minimum: 0, description: "u64; JavaScript clients lose precision above 2^53." }
        sampler:
          type: object
          required: [steps, eta, guidance]
          properties:
            steps: { type: integer, minimum: 0, description: DDIM steps. }
            eta: { type: number, description: DDIM eta (0 = deterministic). }
            guidance: { type: number, description: Classifier-free guidance weight. }
            early_guidance:
              $ref: "#/components/schemas/EarlyGuidance"
              description: Present when the first steps used a stronger weight.
        beat_sync: { $ref: "#/components/schemas/BeatSyncReport" }
        cleanup:
          type: object
          description: Present when the contact clean-up ran; what it changed per dancer, and the partners' separation.
          required: [lead, follow, partners]
          properties:
            lead:
              oneOf:
                - $ref: "#/components/schemas/CleanupReport"
                - { type: "null", description: "The lead was given with the request and kept exactly." }
            follow: { $ref: "#/components/schemas/CleanupReport" }
            partners: { $ref: "#/components/schemas/PartnerReport" }
        loop: { $ref: "#/components/schemas/LoopReport" }

    LoopReport:
      type: object
      description: >-
        Present when the dance was closed into a loop (`loop=true`); measured on the final
        motion, after the clean-up. Displacements are of any joint of either dancer.
      required: [seam_m, largest_step_m, blend_frames, travel_m, turn_rad]
      properties:
        seam_m: { type: number, minimum: 0, description: "The largest displacement from the last frame to the first: the step the played loop takes at its seam, metres." }
        largest_step_m: { type: number, minimum: 0, description: The largest displacement between consecutive frames inside the clip, metres. }
        blend_frames: { type: integer, minimum: 0, description: Frames at the end over which the pose eased into the first frame's (30 at 30 fps). }
        travel_m: { type: number, minimum: 0, description: "How far the couple's midpoint had travelled on the floor from the first frame to the last (taken back over the clip), metres." }
        turn_rad: { type: number, description: "The turn about +Y that brings the lead's heading at the last frame back to the first frame's (spread over the clip), radians in (−π, π]." }

    BeatSyncReport:
      type: object
      description: >-
        Present when beat sync moved the steps (`beat_sync`, on by default; absent for music
        without a dance tempo, under 8 dance beats, or dancers whose feet do not move).
      required: [dance_bpm, steps_bpm, dance_beats, aligned_beats, slowest, fastest, largest_shift_s]
      properties:
        dance_bpm: { type: number, description: "The tempo the steps were moved onto, dance beats per minute." }
        steps_bpm: { type: number, description: "The generated dancers' own beat tempo, BPM." }
        dance_beats: { type: integer, minimum: 0, description: Dance beats in the song. }
        aligned_beats: { type: integer, minimum: 0, description: Dance beats a generated step was moved onto. }
        slowest: { type: number, description: "The slowest local playback speed of the warp (1 = as generated)." }
        fastest: { type: number, description: "The fastest local playback speed of the warp." }
        largest_shift_s: { type: number, minimum: 0, description: "The largest time shift of any frame, seconds." }
    CleanupReport:
      type: object
      required: [locked_leg_frames, plants, floor_lifts, locked_speed_max_m_s, locked_still, pelvis_sink_max_m, sunk_frames]
      properties:
        locked_leg_frames: { type: integer, minimum: 0, description: Leg-frames held by a footplant (both legs). }
        plants: { type: integer, minimum: 0, description: Footplants found (both legs). }
        floor_lifts: { type: integer, minimum: 0, description: Leg-frames whose raw ankle or toe joint was under the floor. }
        locked_speed_max_m_s: { type: number, minimum: 0, description: "The fastest a locked foot (ankle or toe joint, after its landing frames) moves horizontally, m/s." }
        locked_still: { type: number, minimum: 0, maximum: 1, description: "Share of those frame steps where it moves at most 2 cm/s." }
        pelvis_sink_max_m: { type: number, minimum: 0, description: "The deepest the pelvis was lowered so a stretched leg reaches its locked foot, metres (at most 0.08; a hold needing more is let go)." }
        sunk_frames: { type: integer, minimum: 0, description: Frames where the pelvis was lowered by more than 1 mm. }

    PartnerReport:
      type: object
      description: >-
        Where the partners' body volumes (capsules per bone) passed through each other, the dancers
        were moved apart horizontally (half each, or only the follow when the lead was given), the
        push spread over neighbouring frames; arms near a partner's hand reached back to keep it.
      required: [pushed_frames, largest_push_m, held_wrist_frames]
      properties:
        pushed_frames: { type: integer, minimum: 0, description: Frames where the partners were moved apart by more than 1 mm. }
        largest_push_m: { type: number, minimum: 0, description: The largest distance they were moved apart, metres. }
        held_wrist_frames: { type: integer, minimum: 0, description: Wrist-frames (both dancers) that reached back to keep a hand near the partner's. }

    DanceSkeleton:
      type: object
      description: One dancer's joint hierarchy (SMPL order, docs/contracts.md §2).
      required: [joint_names, parents, offsets]
      properties:
        joint_names: { type: array, items: { type: string }, minItems: 1 }
        parents:
          type: array
          items: { type: integer, minimum: -1 }
          description: Parent index per joint, -1 for the root (joint 0); every parent precedes its children.
        offsets:
          type: array
          items: { $ref: "#/components/schemas/DanceVector3" }
          description: >-
            Rest position of each joint relative to its parent, in the parent's frame, metres
            (`offsets[0]` = the pelvis above the floor origin). Rest pose = identity rotations.

    DanceDancer:
      type: object
      description: >-
        One dancer, per frame (`frames = frame_count` rows, `J` = joints). Invariant: `positions`
        are the forward kinematics of `skeleton.offsets`, `root_translation` and `rotations`
        (`p[j] = p[parent] + R_global[parent] · offsets[j]`, `R_global[0] = rotations[0]`).
      required: [skeleton, positions, rotations, root_translation, foot_contacts]
      properties:
        skeleton: { $ref: "#/components/schemas/DanceSkeleton" }
        positions:
          type: array
          description: "`[frames][J × 3]`: global joint positions, metres, joint-major (x, y, z of joint 0, then joint 1, …)."
          items: { type: array, items: { type: number } }
        rotations:
          type: array
          description: >-
            `[frames][J × 4]`: local rotations relative to the parent as unit quaternions
            `x, y, z, w` (glTF order), joint-major; joint 0's is the root's global rotation.
          items: { type: array, items: { type: number } }
        root_translation:
          type: array
          description: "`[frames][3]`: the pelvis position, metres, world frame."
          items: { $ref: "#/components/schemas/DanceVector3" }
        foot_contacts:
          type: array
          description: "`[frames][4]`: 1 = in contact with the floor, columns as `contact_joints`."
          items:
            type: array
            items: { type: integer, enum: [0, 1] }
            minItems: 4
            maxItems: 4

    DanceVector3:
      type: array
      items: { type: number }
      minItems: 3
      maxItems: 3
