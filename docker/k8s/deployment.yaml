# The DuoDance service. Pods are interchangeable: every job record and result is in the bucket
# named by DUODANCE_STORE_URL (configmap.yaml), so any pod answers GET /v1/jobs/{id}.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: duodance
  labels:
    app.kubernetes.io/name: duodance
spec:
  replicas: 2
  selector:
    matchLabels:
      app.kubernetes.io/name: duodance
  strategy:
    type: RollingUpdate
    rollingUpdate:
      maxUnavailable: 0
      maxSurge: 1
  template:
    metadata:
      labels:
        app.kubernetes.io/name: duodance
    spec:
      # preStop pause (5 s) + DUODANCE_SHUTDOWN_GRACE_S (20 s) + margin.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
        seccompProfile:
          type: RuntimeDefault
      topologySpreadConstraints:
        - maxSkew: 1
          topologyKey: kubernetes.io/hostname
          whenUnsatisfiable: ScheduleAnyway
          labelSelector:
            matchLabels:
              app.kubernetes.io/name: duodance
      containers:
        - name: duodance
          image: duodance:0.1.0
          imagePullPolicy: IfNotPresent
          args: ["serve"]
          ports:
            - name: http
              containerPort: 8080
          envFrom:
            - configMapRef:
                name: duodance-config
            - secretRef:
                name: duodance-s3
                optional: true
          # Sizing: benchmarks/shipping.md (docker/bench/peak-rss.sh). CPU: the entrypoint starts
          # one worker per whole CPU of the limit, so request = limit = the worker count.
          # Memory: ~41 MiB + ~1.2 MiB per second of audio per worker (tiny model), plus one
          # upload per queued request: 2 × 600 s songs + 4 queued 64 MiB uploads ≈ 1.7 GiB at
          # worst (limit), two typical songs ≈ 0.6 GiB (request). The shipped default model, one
          # song at a time (BENCHMARKS.md): 703 MiB peak for a 10-minute song with the contact
          # clean-up (the previous default: 642 MiB); two 10-minute songs at once were not
          # measured and may pass the 2 GiB limit.
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 2Gi
          # Models load before the port opens; give a cold node time to read them.
          startupProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 2
            failureThreshold: 30
          # Out of the Service while the engine cannot take work (loading, shutting down).
          readinessProbe:
            httpGet:
              path: /readyz
              port: http
            periodSeconds: 5
            timeoutSeconds: 2
            failureThreshold: 2
          # Restart only a process that no longer answers at all: a busy pod still answers.
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 10
            timeoutSeconds: 3
            failureThreshold: 3
          lifecycle:
            # Lets the endpoint leave the Service before SIGTERM stops the listener.
            preStop:
              sleep:
                seconds: 5
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: ["ALL"]
          volumeMounts:
            - name: data
              mountPath: /var/lib/duodance
            - name: tmp
              mountPath: /tmp
      volumes:
        # Scratch only: with the S3 store nothing here outlives the pod, by design.
        - name: data
          emptyDir:
            sizeLimit: 1Gi
        - name: tmp
          emptyDir:
            sizeLimit: 256Mi
