# Merges the parts written by render-job.yaml into /work/image.png (apply it after that Job
# completed; `turboray merge` refuses missing, duplicated and mismatched parts).
apiVersion: batch/v1
kind: Job
metadata:
  name: turboray-merge
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: turboray:latest
          command: ["sh", "-c", "exec turboray merge /work/parts/part-*.exr -o /work/image.png"]
          volumeMounts:
            - name: work
              mountPath: /work
      volumes:
        - name: work
          persistentVolumeClaim:
            claimName: turboray-work
