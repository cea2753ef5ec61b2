# A sharded `sim eval` as a Kubernetes Indexed Job: one pod per shard (completions = the
# shard count N, given to sim as --shard k8s/N; Kubernetes sets JOB_COMPLETION_INDEX), each
# streaming its episodes to shard-K.jsonl on a shared volume. A failed pod is retried and
# continues its shard with --resume. When every index has completed, run
# merge-job.yaml. Change N in both `completions` and `--shard k8s/N`.
#
#   kubectl apply -f deploy/k8s/results-pvc.yaml
#   kubectl apply -f deploy/k8s/eval-indexed-job.yaml
#   kubectl wait --for=condition=complete job/bliss-eval --timeout=24h
#   kubectl apply -f deploy/k8s/merge-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: bliss-eval
spec:
  completionMode: Indexed
  completions: 100          # N shards
  parallelism: 100          # pods at once
  backoffLimitPerIndex: 3   # retries of one shard (it resumes its file)
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: sim
          image: bliss-sim:latest   # docker build -f deploy/Dockerfile -t bliss-sim .
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -e
              file=/results/shard-${JOB_COMPLETION_INDEX}.jsonl
              if [ -s "$file" ]; then results="--resume $file"; else results="--stream $file"; fi
              exec sim eval worlds/narrow.toml --runs 10000 --seed 1 \
                --shard k8s/100 $results --jobs 1 --quiet
          resources:
            requests: { cpu: "1", memory: 512Mi }
            limits: { cpu: "1", memory: 1Gi }
          volumeMounts:
            - { name: results, mountPath: /results }
      volumes:
        - name: results
          persistentVolumeClaim:
            claimName: bliss-results
