/*
 * srv_openapi.h - GET /api (the service's OpenAPI 3.0 document, generated from api/'s field
 * and process tables) and GET /api.html (the same document for people). srv_openapi.c.
 */
#ifndef SRV_OPENAPI_H
#define SRV_OPENAPI_H

#include "srv.h"

/* info.version of the document: the version of the HTTP interface. */
#define SRV_OPENAPI_VERSION "1.0.0"

/* The document (a new reference; the handlers serve one copy built at first use). */
json_t *srv_openapi_doc(void);

enum MHD_Result srv_h_api(struct srv_req *r);
enum MHD_Result srv_h_api_html(struct srv_req *r);

#endif
