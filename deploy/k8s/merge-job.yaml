# The merge step of deploy/k8s/eval-indexed-job.yaml: the whole batch's table, CSV and
# JSON from the shards' files (what the single-machine run writes), in /results.
#   kubectl apply -f deploy/k8s/merge-job.yaml && kubectl logs -f job/bliss-merge
apiVersion: batch/v1
kind: Job
metadata:
  name: bliss-merge
spec:
  backoffLimit: 1
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: bliss-sim:latest
          command: ["/bin/sh", "-c"]
          args:
            - sim merge /results/shard-*.jsonl --csv /results/runs.csv --json /results/results.json | tee /results/table.txt
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: bliss-results
