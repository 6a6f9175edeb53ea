# An Indexed Job: pod i runs task i (lacquer reads JOB_COMPLETION_INDEX and sizes lavapipe's
# threads from the CPU limit). The plan, the assets and the output folders must be mounted
# at the same paths in the pods as on the machine that planned them.
apiVersion: batch/v1
kind: Job
metadata:
  name: lacquer-turntables
  labels:
    app.kubernetes.io/name: lacquer
spec:
  completionMode: Indexed
  completions: 5
  parallelism: 5
  backoffLimitPerIndex: 2
  maxFailedIndexes: 5
  template:
    metadata:
      labels:
        app.kubernetes.io/name: lacquer
    spec:
      restartPolicy: Never
      containers:
        - name: lacquer
          image: "lacquer:latest"
          command: ["/opt/lacquer/bin/lacquer", "farm", "task", "@TMP@/jobs-k8s/plan.json"]
          resources:
            requests:
              cpu: "2"
            limits:
              cpu: "2"
