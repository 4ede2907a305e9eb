# A turboray render as a Kubernetes Indexed Job: pod K (its completion index) renders part
# K of N onto a shared volume; a second Job merges the parts once the first has completed.
#
#   kubectl apply -f render-job.yaml            # the parts (edit N, the scene and the image)
#   kubectl wait --for=condition=complete job/turboray-render --timeout=24h
#   kubectl apply -f merge-job.yaml             # the merge (same volume)
#
# Requirements: an image with turboray on the PATH (e.g. built from this repository with
# `cargo install --path .`), and a ReadWriteMany volume claim `turboray-work` holding the
# scene (and the files it loads) under /work/scene/. A pod that fails or is evicted is
# retried (backoffLimitPerIndex) and writes the same part (parts are written atomically).
apiVersion: batch/v1
kind: Job
metadata:
  name: turboray-render
spec:
  completionMode: Indexed
  completions: 8        # N: the number of parts (keep equal to PARTS below)
  parallelism: 8        # pods at once
  backoffLimitPerIndex: 3
  maxFailedIndexes: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: render
          image: turboray:latest
          env:
            - name: PARTS
              value: "8"
          command: ["sh", "-c"]
          args:
            - >-
              mkdir -p /work/parts &&
              exec turboray /work/scene/bunny.ray --part "$JOB_COMPLETION_INDEX/$PARTS"
              -o "/work/parts/part-$(printf %05d "$JOB_COMPLETION_INDEX").exr" --quiet
          resources:
            requests:
              cpu: "4"
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: turboray-work
