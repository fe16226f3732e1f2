apiVersion: v1
kind: Service
metadata:
  name: duodance
  labels:
    app.kubernetes.io/name: duodance
spec:
  type: ClusterIP
  selector:
    app.kubernetes.io/name: duodance
  ports:
    - name: http
      port: 80
      targetPort: http
