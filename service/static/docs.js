// The API page: Swagger UI on this server's /openapi.json. No validator badge (it would ask
// validator.swagger.io), nothing fetched from elsewhere.
"use strict";

window.addEventListener("DOMContentLoaded", () => {
  window.ui = SwaggerUIBundle({
    url: "/openapi.json",
    dom_id: "#swagger-ui",
    validatorUrl: null,
    deepLinking: true,
    presets: [SwaggerUIBundle.presets.apis],
    layout: "BaseLayout",
    onComplete: () => { document.body.dataset.ready = "true"; },
  });
});
